# Scalars through TorchRL's CSVLogger (<run dir>/<task>/scalars/); episodes still go to the .rrd.
kind: csv
