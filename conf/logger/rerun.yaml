# Scalars and episodes into <run dir>/<task>.rrd; open with `rerun <file>.rrd`.
kind: rerun
