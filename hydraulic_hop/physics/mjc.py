"""MuJoCo's C functions and MjData's arrays inside numba-compiled code.

The kernels (pogo_kernel.py, leg_kernel.py) run a whole control step, substep loop included, in
compiled code: per substep the force law, then MuJoCo's own ``mj_step2`` / ``mj_step1`` called
directly, with no Python between them. The C functions are declared by symbol name
(``types.ExternalFunction``) and resolved in libmujoco.so, which ``llvmlite`` loads into the
process first, so the compiled code holds no process-specific addresses and numba can cache it on
disk. MjData's arrays reach a kernel as raw addresses (``DataPointers``), one row per simulation,
turned back into array views inside the kernel by ``view``.
"""

from __future__ import annotations

import glob
import hashlib
import os
import pickle
from pathlib import Path

import llvmlite.binding as llvm
import mujoco
import numba
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


def _load_libmujoco() -> None:
    pattern = os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")
    paths = sorted(glob.glob(pattern)) or sorted(glob.glob(os.path.join(
        os.path.dirname(mujoco.__file__), "libmujoco*.dylib")))
    if not paths:
        raise ImportError(f"no MuJoCo shared library next to {mujoco.__file__}")
    llvm.load_library_permanently(paths[0])


def _drop_stale_kernel_caches() -> None:
    """numba keys a cached function on its own file only: a kernel that calls a function of
    another file (leg_kernel -> hydraulics_kernel) would keep stale machine code after an edit
    there. So all kernel caches go together when any kernel source changes."""
    here = Path(__file__).resolve().parent
    sources = sorted(here.glob("*_kernel.py")) + [here / "mjc.py", here / "divergence.py"]
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sources)).hexdigest()
    cache = Path(os.environ.get("NUMBA_CACHE_DIR") or here / "__pycache__")
    stamp = cache / "kernels.sha256"
    try:
        if stamp.exists() and stamp.read_text() == digest:
            return
        cache.mkdir(parents=True, exist_ok=True)
        for stem in [p.stem for p in sources]:
            for old in list(cache.glob(f"{stem}.*.nbi")) + list(cache.glob(f"{stem}.*.nbc")):
                old.unlink()
        stamp.write_text(digest)
    except OSError:  # a read-only install: numba uses its user-wide cache, keyed on mtimes
        pass


_load_libmujoco()
_drop_stale_kernel_caches()

_vp = types.voidptr
mj_step1 = types.ExternalFunction("mj_step1", types.void(_vp, _vp))
mj_step2 = types.ExternalFunction("mj_step2", types.void(_vp, _vp))
mj_forward = types.ExternalFunction("mj_forward", types.void(_vp, _vp))
# mj_solveM(m, d, x, y, n): x = M^-1 y for n right-hand sides (rows of nv)
mj_solveM = types.ExternalFunction("mj_solveM", types.void(_vp, _vp, _vp, _vp, types.intc))
# mj_jacSite(m, d, jacp, jacr, site): the site's translational (and rotational) Jacobian
mj_jacSite = types.ExternalFunction("mj_jacSite", types.void(_vp, _vp, _vp, _vp, types.intc))


@intrinsic
def as_pointer(typingctx, address):
    """An integer address as a void pointer (for the C functions and ``numba.carray``)."""
    sig = types.voidptr(address)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return sig, codegen


@numba.njit(cache=True, inline="always")
def view(address, size):
    """The float64 array of ``size`` at ``address`` (a view: writes go to MjData)."""
    return numba.carray(as_pointer(address), (size,), np.float64)


@numba.njit(cache=True, inline="always")
def int_view(address, size):
    """The int32 array of ``size`` at ``address``."""
    return numba.carray(as_pointer(address), (size,), np.int32)


@numba.njit(cache=True)
def instability_count(warning_number, ids):
    """How many times MuJoCo has reset this simulation for a non-finite state."""
    total = 0
    for w in ids:
        total += warning_number[w]
    return total


# The MjData fields the kernels read or write, by column of the address table.
FIELDS = ("data", "qpos", "qvel", "qfrc_applied", "qfrc_passive", "qfrc_bias", "ctrl",
          "ten_length", "ten_velocity", "site_xpos", "ncon", "warning_number", "time",
          "contact_geom1", "contact_geom2", "contact_dist")
COLUMN = {name: i for i, name in enumerate(FIELDS)}
def _address(array: np.ndarray) -> int:
    return int(array.ctypes.data)


_PROBE_XML = ("<mujoco><worldbody><geom type='plane' size='1 1 1'/><body pos='0 0 .05'>"
              "<freejoint/><geom type='sphere' size='.1'/></body></worldbody></mujoco>")


def _contact_offsets() -> tuple[int, int, int, int]:
    """(byte offsets of geom1, geom2, dist in mjContact, sizeof(mjContact)), from a model with
    one contact. MuJoCo allocates the contact list at the start of the arena."""
    model = mujoco.MjModel.from_xml_string(_PROBE_XML)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    arena = _arena_address(data)
    contact = data.contact
    return (_address(contact.geom1) - arena, _address(contact.geom2) - arena,
            _address(contact.dist) - arena, int(contact.dist.strides[0]))


def _arena_address(data: mujoco.MjData) -> int:
    """mjData.arena (mjdata.h: time, energy[2], buffer, arena), checked against buffer = qpos."""
    import ctypes

    time = data._address + _probe_offset(data, "time", np.float64)
    buffer = ctypes.c_uint64.from_address(time + 24).value
    if buffer != _address(data.qpos):
        raise RuntimeError("unexpected mjData layout: buffer does not start with qpos")
    return ctypes.c_uint64.from_address(time + 32).value


class DataPointers:
    """Addresses of the ``FIELDS`` of a list of MjData: an (N, len(FIELDS)) int64 table.

    The MjData objects are kept alive here; the addresses stay valid as long as they live.
    """

    def __init__(self, datas: list[mujoco.MjData]):
        self.datas = list(datas)
        self.table = np.empty((len(self.datas), len(FIELDS)), dtype=np.int64)
        geom1, geom2, dist, stride = _contact_offsets()
        for i, d in enumerate(self.datas):
            arena = _arena_address(d)
            row = {"data": d._address, "qpos": _address(d.qpos), "qvel": _address(d.qvel),
                   "qfrc_applied": _address(d.qfrc_applied),
                   "qfrc_passive": _address(d.qfrc_passive), "qfrc_bias": _address(d.qfrc_bias),
                   "ctrl": _address(d.ctrl), "ten_length": _address(d.ten_length),
                   "ten_velocity": _address(d.ten_velocity),
                   "site_xpos": _address(d.site_xpos),
                   "ncon": d._address + _ncon_offset(d),
                   "warning_number": _address(d.warning.number), "time": _time_address(d),
                   "contact_geom1": arena + geom1, "contact_geom2": arena + geom2,
                   "contact_dist": arena + dist}
            self.table[i] = [row[name] for name in FIELDS]
        self.contact_stride = stride  # bytes per mjContact


def _ncon_offset(data: mujoco.MjData) -> int:
    return _probe_offset(data, "ncon", np.int32)


def _time_address(data: mujoco.MjData) -> int:
    return data._address + _probe_offset(data, "time", np.float64)


_OFFSETS: dict[str, int] = {}
_PROBE_WINDOW = 4096  # bytes after mjData.warning that hold the sizes, flags and time


def _probe_offset(data: mujoco.MjData, name: str, dtype) -> int:
    """Byte offset in mjData of the scalar ``name`` (the bindings hand out copies of scalars).

    Found once per process: a marker written through the bindings is searched for in the
    header's bytes after ``warning`` (mjdata.h: the counters, then ncon ... time).
    """
    if name not in _OFFSETS:
        import ctypes

        start = _address(data.warning.number) - data._address
        saved = getattr(data, name)
        hits = None
        for marker in (-123456789, -987654321):
            setattr(data, name, dtype(marker))
            raw = bytes((ctypes.c_char * _PROBE_WINDOW).from_address(data._address + start))
            needle = np.array([marker], dtype=dtype).tobytes()
            found = {i for i in range(0, _PROBE_WINDOW - len(needle) + 1, 4)
                     if raw[i:i + len(needle)] == needle}
            hits = found if hits is None else hits & found
        setattr(data, name, saved)
        if len(hits) != 1:
            raise RuntimeError(f"cannot locate mjData.{name} ({len(hits)} candidates)")
        _OFFSETS[name] = start + hits.pop()
    return _OFFSETS[name]



def mujoco_states(datas) -> list[bytes]:
    """Every ``MjData`` of ``datas``, whole (pickled): the derived quantities and the contact
    list of the last substep included, which the kernels read before their next mj_step1, so
    ``set_mujoco_states`` continues bit for bit (the integration state alone does not: the leg
    drifted by 3% in a training return after a resume)."""
    return [pickle.dumps(data) for data in datas]


def set_mujoco_states(model, datas, saved: list[bytes]) -> None:
    """Copy ``mujoco_states``' data into ``datas`` in place (the kernels hold their addresses)."""
    if len(saved) != len(datas):
        raise ValueError(f"{len(saved)} saved MuJoCo states for {len(datas)} simulations")
    for data, blob in zip(datas, saved):
        mujoco.mj_copyData(data, model, pickle.loads(blob))
