"""Weights from outside the project, loaded safely. A .pt is a pickle, and Ultralytics loads it
with weights_only=False: unpickling calls whatever the file names (os.system, eval, ...). Before
a .pt reaches PyTorch, its pickle's imports are read without running it, and only what a YOLO
checkpoint is made of is allowed: torch's storages, tensors and nn modules, Ultralytics' model
classes, plain containers and numpy arrays. A file that names anything else is refused in one
line; CLASP_TRUST_WEIGHTS=FILE[:FILE...] loads the named files anyway, for a user who knows
where they came from."""

from __future__ import annotations

import io
import os
import pickletools
import zipfile
from pathlib import Path

from ..errors import InputError

TRUST_ENV = "CLASP_TRUST_WEIGHTS"
# (module, name) a checkpoint may import: a module and every name in it, or a module and a
# predicate on the name.
ALLOWED = {
    "torch": lambda n: n.endswith("Storage") or n in {"Size", "device", "dtype"} or n in TORCH_DTYPES,
    "torch._utils": lambda n: n.startswith("_rebuild_"),
    "torch.nn.parameter": lambda n: n == "Parameter",
    "collections": lambda n: n in {"OrderedDict", "defaultdict"},
    "builtins": lambda n: n in {"set", "frozenset", "slice", "dict", "list", "tuple", "bytearray"},
    "__builtin__": lambda n: n in {"set", "frozenset", "slice", "dict", "list", "tuple", "bytearray"},
    "numpy": lambda n: n in {"dtype", "ndarray"},
    "numpy.core.multiarray": lambda n: n in {"_reconstruct", "scalar"},
    "numpy._core.multiarray": lambda n: n in {"_reconstruct", "scalar"},
    "_codecs": lambda n: n == "encode",  # how numpy pickles its bytes
    "datetime": lambda n: n in {"datetime", "date", "timedelta", "timezone"},
    "types": lambda n: n == "SimpleNamespace",
    "pathlib": lambda n: n in {"Path", "PosixPath", "WindowsPath"},
    "ultralytics.utils": lambda n: n == "IterableSimpleNamespace",
}
ALLOWED_PACKAGES = ("torch.nn.modules.", "ultralytics.nn.")  # module classes (no functions are called)
TORCH_DTYPES = {"float16", "float32", "float64", "bfloat16", "int8", "int16", "int32", "int64", "uint8", "bool"}


def pickle_imports(data: bytes) -> set[tuple[str, str]]:
    """The (module, name) pairs a pickle would import, read without unpickling it."""
    found, strings = set(), []
    for op, arg, _ in pickletools.genops(io.BytesIO(data)):
        if isinstance(arg, str):
            strings.append(arg)
        if op.name == "GLOBAL":
            module, name = arg.split(" ", 1)
            found.add((module, name))
        elif op.name == "STACK_GLOBAL":
            if len(strings) < 2:
                raise ValueError("STACK_GLOBAL without its module and name")
            found.add((strings[-2], strings[-1]))
    return found


def allowed(module: str, name: str) -> bool:
    if module.startswith(ALLOWED_PACKAGES):
        return not name.startswith("_") or name == "__init__"
    rule = ALLOWED.get(module)
    return bool(rule and rule(name))


def _pickles(path: Path) -> list[bytes]:
    """The pickles in a .pt: a torch zip archive holds them as */data.pkl, an old one is one."""
    if zipfile.is_zipfile(path):
        with zipfile.ZipFile(path) as z:
            return [z.read(n) for n in z.namelist() if n.endswith(".pkl")]
    return [path.read_bytes()]


def trusted(path: Path) -> bool:
    named = [Path(p).resolve() for p in os.environ.get(TRUST_ENV, "").split(os.pathsep) if p]
    return path.resolve() in named


def check_weights(path: Path) -> None:
    """Refuse a .pt whose pickle would import anything a YOLO checkpoint does not hold."""
    path = Path(path)
    if trusted(path):
        return
    try:
        refused = sorted({f"{m}.{n}" for data in _pickles(path) for m, n in pickle_imports(data) if not allowed(m, n)})
    except (ValueError, zipfile.BadZipFile, OSError, EOFError) as exc:
        raise InputError(f"{path}: not a PyTorch weights file ({exc})") from None
    if refused:
        raise InputError(
            f"{path}: refused: loading it would run {', '.join(refused[:3])}{' ...' if len(refused) > 3 else ''} "
            f"(a .pt is a pickle); set {TRUST_ENV}={path} if you trust where it came from"
        )
