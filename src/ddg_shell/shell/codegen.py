"""User-written densities with exact derivatives: a sympy expression -> generated numba code, cached on disk.

The user writes the stretching and bending densities ``W_s`` and ``W_b``
(``densities``: the face energy is ``A_e rho (t W_s + t^3/12 W_b)``) as sympy
expressions of the invariants of the mixed tensors

    C = A^-1 a          (stretch; the identity at rest)
    K = A^-1 (b - b*)   (curvature change)

returned by ``invariants()`` (``trC, detC, trC2 = tr C^2, trK, detK,
trK2 = tr K^2, trCK = tr(C K)``), of the material's ``E, nu, mu, lam`` and of
further parameters of their own (any other symbol; values through
``Density.with_parameters``).  ``density_from_expression`` substitutes the
invariants by their expressions in the six face quantities, differentiates
symbolically (gradient 6, Hessian 6 x 6), prints numba source with common
subexpressions shared, and imports it.  ``C`` enters through the metric
change (``tr C = 2 + tr G``, ``det C = 1 + tr G + det G``, ``G = A^-1 da``)
so that constants cancel symbolically (``tr C - 2`` is exactly ``tr G``),
and ``log(1 + x)`` is printed as ``log1p(x)``.

The generated module is written to the user's cache directory
(``$DDG_SHELL_CACHE``, else ``$XDG_CACHE_HOME/ddg_shell``, else
``~/.cache/ddg_shell``; subfolder ``densities``), named by a SHA-256 key of
the expressions' ``srepr``, the library version and the generator version,
and numba caches its compiled code beside it, so a second process imports
it instead of differentiating and compiling again.  A cache file is code:
its first lines record its key and a digest of its body, and a file whose
key or digest does not match is regenerated, never imported.

Expressions are sympy objects built in Python: strings are refused (parsing
a string with sympy evaluates it as code).
"""

from __future__ import annotations

import hashlib
import importlib.util
import keyword
import os
import sys
from pathlib import Path
from types import SimpleNamespace

from .assemble import KERNEL_ARGUMENTS
from .densities import MATERIAL_PARAMETERS, Density

#: bump when the generated source changes shape (invalidates every cache entry)
GENERATOR_VERSION = "1"
INVARIANTS = ("trC", "detC", "trC2", "trK", "detK", "trK2", "trCK")
_QUANTITIES = ("d11", "d12", "d22", "b11", "b12", "b22")
_HEADER = "# ddg_shell generated density\n"
#: names the generated code uses itself
_RESERVED = set(_QUANTITIES) | {"p", "q", "r", "s11", "s12", "s22", "A11", "A12", "A22", "ks", "kb", "f", "g",
                                 "ref_metric", "ainv", "bstar", "k_stretch", "k_bend", "face_data", "params", "mode",
                                 "dW", "d2W", "e_s", "e_b", "math", "numba", "face_loop", "density", "kernel",
                                 "PARAMETERS"}


def invariants() -> SimpleNamespace:
    """sympy symbols of the invariants (``INVARIANTS``) and the material constants ``E, nu, mu, lam``."""
    import sympy

    return SimpleNamespace(**{name: sympy.Symbol(name) for name in INVARIANTS + MATERIAL_PARAMETERS})


def cache_dir() -> Path:
    """Folder of the generated densities (created on first use)."""
    root = os.environ.get("DDG_SHELL_CACHE")
    if not root:
        xdg = os.environ.get("XDG_CACHE_HOME")
        root = os.path.join(xdg, "ddg_shell") if xdg else os.path.join(os.path.expanduser("~"), ".cache", "ddg_shell")
    path = Path(root) / "densities"
    path.mkdir(parents=True, exist_ok=True)
    return path


def _as_expression(value, what):
    import sympy

    if isinstance(value, sympy.Basic):
        return value
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return sympy.Float(value) if isinstance(value, float) else sympy.Integer(value)
    raise TypeError(f"{what} must be a sympy expression built in Python (or a number); got {type(value).__name__}"
                    + (" (strings are refused: parsing one evaluates it as code)" if isinstance(value, str) else ""))


def density_from_expression(stretching, bending, name: str = "custom", **values) -> Density:
    """A ``Density`` from sympy expressions of ``W_s`` and ``W_b`` (module docstring), compiled and cached.

    ``values`` sets the expressions' own parameters (``Density.with_parameters``).
    """
    import sympy

    stretching = _as_expression(stretching, "stretching")
    bending = _as_expression(bending, "bending")
    symbols = {s.name for s in (stretching.free_symbols | bending.free_symbols)}
    clash = sorted(s for s in symbols - set(INVARIANTS)
                   if s in _RESERVED or s.startswith("t_") or not s.isidentifier() or keyword.iskeyword(s))
    if clash:
        raise ValueError(f"symbol names {clash} are reserved by the generated code or not identifiers; rename them")
    parameters = tuple(sorted(symbols - set(INVARIANTS)))
    from .. import __version__

    key = hashlib.sha256("|".join((__version__, GENERATOR_VERSION, sympy.srepr(stretching), sympy.srepr(bending)))
                         .encode()).hexdigest()
    path = cache_dir() / f"density_{key[:32]}.py"
    if not _matches(path, key):
        source = _generate(stretching, bending, parameters, name)
        body = f'"""Density {name!r} generated by ddg_shell.shell.codegen; regenerated when it does not match."""\n' + source
        text = f"{_HEADER}# key: {key}\n# body: {hashlib.sha256(body.encode()).hexdigest()}\n{body}"
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)  # atomic: a concurrent reader sees the old file or the new one
    module = _import(path, key)
    return Density(name, module.kernel, 6, parameters).with_parameters(**values)


def _matches(path: Path, key: str) -> bool:
    """True if ``path`` holds the generated module of ``key`` with an intact body."""
    try:
        text = path.read_text()
    except (FileNotFoundError, UnicodeDecodeError):
        return False
    lines = text.split("\n", 3)
    if len(lines) < 4 or lines[0] + "\n" != _HEADER or lines[1] != f"# key: {key}":
        return False
    return lines[2] == f"# body: {hashlib.sha256(lines[3].encode()).hexdigest()}"


def _import(path: Path, key: str):
    name = f"ddg_shell_density_{key[:32]}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # numba's cache locates functions through their module
    spec.loader.exec_module(module)
    return module


def _substitutions():
    """Symbols of the face quantities and rest data, and the invariants in terms of them."""
    import sympy

    d11, d12, d22, b11, b12, b22 = sympy.symbols(" ".join(_QUANTITIES))
    p, q, r, s11, s12, s22 = sympy.symbols("p q r s11 s12 s22")
    Ai = sympy.Matrix([[p, q], [q, r]])
    G = Ai * sympy.Matrix([[d11, d12], [d12, d22]])
    K = Ai * sympy.Matrix([[b11 - s11, b12 - s12], [b12 - s12, b22 - s22]])
    trG, detG = G.trace(), (p * r - q**2) * (d11 * d22 - d12**2)
    trK, detK = K.trace(), (p * r - q**2) * ((b11 - s11) * (b22 - s22) - (b12 - s12) ** 2)
    trC, detC = 2 + trG, 1 + trG + detG
    values = {"trC": trC, "detC": detC, "trC2": trC**2 - 2 * detC, "trK": trK, "detK": detK,
              "trK2": trK**2 - 2 * detK, "trCK": trK + (G * K).trace()}
    return (d11, d12, d22, b11, b12, b22), values, detC


def _generate(stretching, bending, parameters, name) -> str:
    """Python source of the generated module: ``density`` (see ``assemble``) and its cached ``kernel``."""
    import sympy
    from sympy.codegen.cfunctions import log1p
    from sympy.printing.pycode import PythonCodePrinter

    quantities, values, detC = _substitutions()
    by_name = {s.name: s for s in stretching.free_symbols | bending.free_symbols}
    subs = {by_name[n]: v for n, v in values.items() if n in by_name}
    ks, kb = sympy.symbols("ks kb")
    Ws, Wb = ks * stretching.xreplace(subs), kb * bending.xreplace(subs)
    total = Ws + Wb
    grad = [sympy.diff(total, v) for v in quantities]
    hess = {(i, j): sympy.diff(grad[i], quantities[j]) for i in range(6) for j in range(i, 6)}

    def as_log1p(e):
        return e.replace(lambda u: isinstance(u, sympy.log) and isinstance(u.args[0], sympy.Add)
                         and u.args[0].as_coeff_Add()[0] == 1, lambda u: log1p(u.args[0] - 1))

    printer = PythonCodePrinter({"fully_qualified_modules": True})

    def block(exprs, targets, indent="        "):
        temps, reduced = sympy.cse([as_log1p(e) for e in exprs], symbols=sympy.numbered_symbols("t_"))
        lines = [f"{indent}{printer.doprint(t)} = {printer.doprint(v)}" for t, v in temps]
        lines += [f"{indent}{target} = {printer.doprint(v)}" for target, v in zip(targets, reduced)]
        return lines

    pairs = sorted(hess)
    lines = [
        "import math", "", "import numba", "", "from ddg_shell.shell.assemble import face_loop", "",
        f"PARAMETERS = {parameters!r}", "", "",
        "@numba.njit(cache=True, inline='always')",
        "def density(f, g, ref_metric, ainv, bstar, k_stretch, k_bend, face_data, params, mode, dW, d2W):",
        "    d11, d12, d22, b11, b12, b22 = g[0], g[1], g[2], g[3], g[4], g[5]",
        "    A11, A12, A22 = ref_metric[f, 0], ref_metric[f, 1], ref_metric[f, 2]",
        "    p, q, r = ainv[f, 0], ainv[f, 1], ainv[f, 2]",
        "    s11, s12, s22 = bstar[f, 0], bstar[f, 1], bstar[f, 2]",
        "    ks, kb = k_stretch[f], k_bend[f]",
    ]
    lines += [f"    {n} = params[{i}]" for i, n in enumerate(parameters)]
    lines += [f"    if not {printer.doprint(detC)} > 0.0:", "        return math.inf, math.inf", "    if mode == 0:"]
    lines += block([Ws, Wb], ["e_s", "e_b"])
    lines += ["        return e_s, e_b", "    if mode == 1:"]
    lines += block([Ws, Wb] + grad, ["e_s", "e_b"] + [f"dW[{i}]" for i in range(6)])
    lines += ["        return e_s, e_b"]
    hess_lines = block([Ws, Wb] + grad + [hess[ij] for ij in pairs],
                       ["e_s", "e_b"] + [f"dW[{i}]" for i in range(6)] + [f"d2W[{i}, {j}]" for i, j in pairs], "    ")
    lines += hess_lines
    lines += [f"    d2W[{j}, {i}] = d2W[{i}, {j}]" for i, j in pairs if i != j]
    lines += ["    return e_s, e_b", "", "",
              "@numba.njit(cache=True)", f"def kernel({KERNEL_ARGUMENTS}):",
              f"    return face_loop(density, 6, {KERNEL_ARGUMENTS})", ""]
    return "\n".join(lines)
