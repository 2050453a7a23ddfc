"""Atomic file writes, checkpoints keyed on the problem, and readers that name a corrupt file.

Writes
    Every write goes to a temporary file in the target's folder, is flushed to
    disk, then renamed over the target (``os.replace`` is atomic on POSIX): an
    interrupted run (SIGINT, a crash, a full disk) leaves the previous file or
    none, never half a file.  ``atomic_path`` gives the temporary path to
    writers that want a file name (matplotlib, meshio, ``np.savez``).

Problem fingerprints
    ``fingerprint(forms=..., constraints=..., settings=...)`` hashes what
    defines a computation: meshes, materials, every form's and constraint's
    arrays and scalars, run settings.  Each object is hashed through its
    ``fingerprint()`` method when it has one, else through its attributes:
    public ones, plus private ones holding numpy arrays (other private
    attributes are caches: sparsity patterns, factorizations, solved-state
    histories).  Functions hash by name, code, constants, defaults and
    closure (a parameter setter's captured load, say).  The result maps a
    path (``"forms.forms[0].material.E"``, to depth ``PART_DEPTH``) to its
    SHA-1, so a mismatch can say *what* differs.  A checkpoint stores it under
    ``meta["problem"]``; ``resume_from`` refuses one written for another
    problem with a ``CheckpointMismatch`` naming the file and the differing
    parts.

Resuming and discarding
    Readers (``load_checkpoint``, ``load_npz``, ``read_json``) turn a truncated
    or corrupt file into a ``CheckpointError`` naming it.  The environment
    variable ``DDG_SHELL_RESUME`` steers the validation suites: ``1`` resumes
    from saved states, ``discard`` ignores every existing checkpoint (corrupt
    or of another problem) and recomputes, overwriting it; unset or ``0``
    leaves each suite's default.  ``resume="discard"`` does the same for one
    library call.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import json
import logging
import os
import shutil
import tempfile
import types
import zipfile
from pathlib import Path

import numpy as np

from .errors import CheckpointError, CheckpointMismatch

_log = logging.getLogger(__name__)

RESUME_ENV = "DDG_SHELL_RESUME"
PART_DEPTH = 4  # depth of the per-part digests a fingerprint keeps (for saying what differs)
_DISCARD_HINT = f"delete it, or rerun with {RESUME_ENV}=discard (resume='discard') to recompute"


# ----------------------------------------------------------------------------- atomic writes
@contextlib.contextmanager
def atomic_path(path):
    """Context manager yielding a temporary path next to ``path`` (same suffix); renamed over it on success.

    On any exception (KeyboardInterrupt included) the temporary file is removed and ``path`` is untouched.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}")
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb+") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temp file + rename)."""
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        handle.write(data)


def atomic_write_text(path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


def save_npz(path, arrays: dict, compressed: bool = False) -> None:
    """Atomically write numpy ``arrays`` (name -> array) to the ``.npz`` file ``path``."""
    buffer = io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(buffer, **arrays)
    atomic_write_bytes(path, buffer.getvalue())


def save_checkpoint(path, arrays: dict, meta: dict, compressed: bool = False) -> None:
    """Atomically save numpy ``arrays`` and a JSON-serializable ``meta`` dict to an ``.npz`` file."""
    save_npz(path, dict(arrays, __meta__=np.array(json.dumps(meta))), compressed)


def state_file(checkpoint, index: int) -> Path:
    """Where state ``index`` of a run checkpointed at ``checkpoint`` is kept (``<checkpoint>.states/``; ``.npz``
    written once per state, so a long run's checkpoint does not rewrite every earlier state)."""
    return Path(f"{checkpoint}.states") / f"state_{index:06d}.npz"


def remove_checkpoint(path) -> None:
    """Delete a checkpoint and its saved states (nothing happens when there are none)."""
    Path(path).unlink(missing_ok=True)
    shutil.rmtree(Path(f"{path}.states"), ignore_errors=True)


# ----------------------------------------------------------------------------- readers
_CORRUPT = (zipfile.BadZipFile, EOFError, ValueError, KeyError, OSError, UnicodeDecodeError)


def load_npz(path) -> dict:
    """Every array of the ``.npz`` file ``path`` (name -> array); a corrupt file raises ``CheckpointError``."""
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise
    except _CORRUPT as err:  # truncated zip, empty file, bad member
        raise CheckpointError(f"{path}: unreadable checkpoint ({type(err).__name__}: {err}); "
                              f"{_DISCARD_HINT}") from err


def load_checkpoint(path):
    """``(arrays, meta)`` from a file written by ``save_checkpoint``; ``CheckpointError`` if corrupt."""
    arrays = load_npz(path)
    if "__meta__" not in arrays:
        raise CheckpointError(f"{path}: not a ddg_shell checkpoint (no metadata); {_DISCARD_HINT}")
    try:
        meta = json.loads(str(arrays.pop("__meta__")))
    except ValueError as err:
        raise CheckpointError(f"{path}: corrupt checkpoint metadata ({err}); {_DISCARD_HINT}") from err
    return arrays, meta


def read_json(path):
    """The JSON document in ``path``; a truncated or corrupt file raises ``CheckpointError``."""
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise
    except (ValueError, UnicodeDecodeError) as err:
        raise CheckpointError(f"{path}: corrupt JSON ({err}); {_DISCARD_HINT}") from err


# ----------------------------------------------------------------------------- fingerprints
def fingerprint(**parts) -> dict:
    """``{path: sha1}`` of each named part and of its attributes / items down to ``PART_DEPTH``.

    ``fingerprint(forms=shell + load, constraints=[clamp], settings=dict(step=0.1))``; the
    entry of a part's own name (``"forms"``) covers the whole part.
    """
    walker = _Walker()
    for name, value in parts.items():
        walker.digest(value, name, 0)
    return walker.parts


def differences(stored: dict, current: dict) -> list:
    """The deepest paths whose digests differ between two fingerprints (or that only one has)."""
    changed = sorted(k for k in set(stored) | set(current) if stored.get(k) != current.get(k))
    return [k for k in changed if not any(o != k and _is_below(o, k) for o in changed)]


def _is_below(path: str, parent: str) -> bool:
    return path.startswith(parent) and path[len(parent):len(parent) + 1] in (".", "[")


def check_fingerprint(path, stored: dict | None, current: dict) -> None:
    """Raise ``CheckpointMismatch`` naming ``path`` and what differs unless ``stored == current``."""
    if stored is None:
        raise CheckpointMismatch(f"{path}: the problem differs (the checkpoint carries no problem fingerprint: "
                                 f"written by an older version); {_DISCARD_HINT}")
    if stored != current:
        diff = differences(stored, current)
        shown = ", ".join(diff[:8]) + (f" and {len(diff) - 8} more" if len(diff) > 8 else "")
        raise CheckpointMismatch(f"{path}: the problem differs from the one this checkpoint was written for "
                                 f"(changed: {shown}); {_DISCARD_HINT}")


def discard_requested(resume="check") -> bool:
    """Whether existing checkpoints are to be ignored: ``resume == "discard"`` or ``DDG_SHELL_RESUME=discard``."""
    if resume not in ("check", "discard"):
        raise ValueError(f"resume must be 'check' or 'discard'; got {resume!r}")
    return resume == "discard" or resume_env() == "discard"


def resume_env() -> str | None:
    """``DDG_SHELL_RESUME``: "1" (resume saved states), "discard" (recompute them) or None (unset, "" or "0")."""
    value = os.environ.get(RESUME_ENV, "").strip()
    if value in ("", "0"):
        return None
    if value not in ("1", "discard"):
        raise ValueError(f"{RESUME_ENV} must be 1 (resume), discard (recompute) or 0; got {value!r}")
    return value


def resume_from(path, problem: dict, resume="check"):
    """``(arrays, meta)`` of checkpoint ``path`` when it exists and was written for ``problem``, else None.

    ``problem``: a ``fingerprint``.  With ``discard_requested(resume)`` an existing file is ignored (the
    caller recomputes and overwrites it).  A corrupt file raises ``CheckpointError``, one of another
    problem ``CheckpointMismatch``, both naming the file.
    """
    discard = discard_requested(resume)
    if path is None or not Path(path).exists():
        return None
    if discard:
        _log.info("discarding checkpoint %s", path)
        return None
    arrays, meta = load_checkpoint(path)
    check_fingerprint(path, meta.get("problem"), problem)
    return arrays, meta


class _Walker:
    """Digests of an object graph (memoized by identity, cycle-safe), recording per-path digests."""

    def __init__(self):
        self.parts: dict = {}
        self._memo: dict = {}
        self._active: set = set()
        self._keep: list = []  # keeps memoized objects alive so their ids stay unique

    def digest(self, obj, path: str, depth: int) -> str:
        key = id(obj)
        if key in self._memo:
            out = self._memo[key]
        elif key in self._active:
            out = _sha1(b"<cycle>")
        else:
            self._active.add(key)
            try:
                out = self._compute(obj, path, depth)
            finally:
                self._active.discard(key)
            if not _is_scalar(obj):
                self._memo[key] = out
                self._keep.append(obj)
        if depth <= PART_DEPTH:
            self.parts[path] = out
        return out

    def _children(self, items, path: str, depth: int, item_path) -> list:
        return [(name, self.digest(value, item_path(path, name), depth + 1)) for name, value in items]

    def _compute(self, obj, path: str, depth: int) -> str:
        if _is_scalar(obj):
            return _sha1(f"{type(obj).__name__}:{_scalar_text(obj)}".encode())
        if isinstance(obj, np.ndarray):
            if obj.dtype == object:
                return self._sequence("ndarray", obj.tolist(), path, depth)
            head = f"ndarray:{obj.dtype.str}:{obj.shape}:".encode()
            return _sha1(head + np.ascontiguousarray(obj).tobytes())
        if isinstance(obj, (list, tuple)):
            return self._sequence(type(obj).__name__, obj, path, depth)
        if isinstance(obj, (set, frozenset)):
            return _sha1(("set:" + ",".join(sorted(self.digest(v, path, PART_DEPTH + 1) for v in obj))).encode())
        if isinstance(obj, dict):
            items = sorted(((str(k), v) for k, v in obj.items()), key=lambda kv: kv[0])
            return self._combine("dict", self._children(items, path, depth, _attr_path))
        if isinstance(obj, (types.FunctionType, types.MethodType)):
            return self._function(obj, path, depth)
        if isinstance(obj, (type, types.ModuleType, types.BuiltinFunctionType)) or callable(obj) and not hasattr(
                obj, "__dict__"):
            return _sha1(f"{type(obj).__name__}:{getattr(obj, '__qualname__', getattr(obj, '__name__', ''))}".encode())
        py_func = getattr(obj, "py_func", None)  # a numba dispatcher: its Python function, not its compiled
        if isinstance(py_func, types.FunctionType):  # overloads (in-process compiles hold numba IR)
            return self._function(py_func, path, depth)
        own = getattr(obj, "fingerprint", None)
        if callable(own) and not isinstance(obj, type):
            return self._combine(_type_name(obj), [("fingerprint", self.digest(own(), path, depth))])
        return self._combine(_type_name(obj), self._children(_attributes(obj), path, depth, _attr_path))

    def _sequence(self, kind: str, seq, path: str, depth: int) -> str:
        return self._combine(kind, self._children(enumerate(seq), path, depth, _item_path))

    def _function(self, fn, path: str, depth: int) -> str:
        """A function by name, code, constants, defaults and closure (``path.<free variable>``); a bound
        method by its function and ``path.self``."""
        if isinstance(fn, types.MethodType):
            return self._combine("method", [("name", fn.__func__.__qualname__),
                                            ("self", self.digest(fn.__self__, f"{path}.self", depth + 1))])
        code = fn.__code__
        cells = [(n, c.cell_contents) for n, c in zip(code.co_freevars, fn.__closure__ or ()) if _cell_filled(c)]
        consts = [c for c in code.co_consts if _is_scalar(c)]
        return self._combine("function", [("name", fn.__qualname__), ("code", _sha1(code.co_code)),
                                          ("consts", self.digest(consts, path, PART_DEPTH + 1)),
                                          ("defaults", self.digest(fn.__defaults__, path, PART_DEPTH + 1))]
                             + self._children(cells, path, depth, _attr_path))

    @staticmethod
    def _combine(kind: str, children: list) -> str:
        return _sha1((kind + "{" + ";".join(f"{k}={d}" for k, d in children) + "}").encode())


def _attributes(obj) -> list:
    """(name, value) pairs that define ``obj``: public attributes and private numpy arrays, by name."""
    if hasattr(obj, "__dict__"):
        items = vars(obj).items()
    else:
        names = [s for cls in type(obj).__mro__ for s in getattr(cls, "__slots__", ())]
        items = [(n, getattr(obj, n)) for n in names if hasattr(obj, n)]
    return sorted(((k, v) for k, v in items if not k.startswith("_") or isinstance(v, np.ndarray)),
                  key=lambda kv: kv[0])


def _type_name(obj) -> str:
    cls = type(obj)
    return f"{cls.__module__}.{cls.__qualname__}" + (":dataclass" if dataclasses.is_dataclass(obj) else "")


def _attr_path(path: str, name) -> str:
    return f"{path}.{name}"


def _item_path(path: str, index) -> str:
    return f"{path}[{index}]"


def _is_scalar(obj) -> bool:
    return obj is None or isinstance(obj, (bool, int, float, complex, str, bytes, np.generic, Path))


def _scalar_text(obj) -> str:
    if isinstance(obj, np.generic):
        obj = obj.item()
    return repr(float(obj)) if isinstance(obj, float) else repr(obj)


def _cell_filled(cell) -> bool:
    try:
        cell.cell_contents
    except ValueError:
        return False
    return True


def _sha1(data: bytes) -> str:
    return hashlib.sha1(data).hexdigest()
