"""Every measured number of the README and the documentation, taken from its record.

A figure a page states (a maximum deviation, a share of the bound, a time, a speed-up) is a
*fact*: a named value read from a record the code wrote (the case study's landed report, the
validation set's and the robustness study's JSON, a benchmark's JSON), formatted once.
``docs/facts/*.toml`` define them, one file per page (``[facts.NAME]`` tables), together with
the page's ``allowed`` literals: the numbers that are definitions, not measurements (the
paper's 300 MW step, a 0.05 s sample time, a 5 % droop).

* The pages use a fact as a MyST substitution, ``{{ NAME }}`` (``conf.py`` passes
  :func:`values` to MyST).
* ``README.md`` is generated from ``docs/facts/README.md.in`` by ``python docs/facts.py``;
  the suite checks that the file equals its rendering (a number edited by hand fails).
* :func:`unrecorded` lists, per page, every figure in the prose (outside code, maths and
  links) that looks measured (a decimal, a percentage, a time, a ratio) and is neither a fact
  nor an allowed literal: the suite requires none.

A fact's table: ``record`` (a key of :data:`RECORDS`) and ``path`` (dot-separated keys and
list indices into it), or ``expr`` (a Python expression over ``r``, the loaded records, with
``median``, ``min``, ``max``, ``len``, ``sum``, ``abs``, ``round``, ``isinstance``,
``str``), or ``code`` (Python statements that
compute a property of the stock models cheaply, in well under a second, and assign it to
``value``: a time constant, the test system's inertia); ``format`` (a format spec, default
``g``) and ``scale`` (a factor applied first, e.g. 100 for a percentage).
"""

from __future__ import annotations

import json
import os
import re
import statistics
import sys
import tempfile
import tomllib
from functools import cache
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
FACTS = HERE / "facts"
TEMPLATE = FACTS / "README.md.in"
README = ROOT / "README.md"

#: The records a fact may read, by key: each written by the code (the command that writes it
#: is named on the page that shows it).
RECORDS = {
    "case": "tests/data/landed/case-study-rts.json",
    "calibrated": "tests/data/landed/case-study-calibrated.json",
    "sensitivity": "docs/study/sensitivity.json",
    "validation": "docs/study/validation.json",
    "robustness": "docs/study/robustness.json",
    "ablation": "docs/study/ampc_ablation.json",
    "bound_starts": "docs/study/bound_starts.json",
    "bound_smoothing": "docs/study/bound_smoothing.json",
    "validation_v4": "docs/study/before/validation-v4.json",
    "variant_no_terminal": "docs/study/ampc_variant_no_terminal.json",
    "variant_terminal_step": "docs/study/ampc_variant_terminal_step.json",
    "variant_terminal_no_decay": "docs/study/ampc_variant_terminal_no_decay.json",
    "bench_ampc": "docs/benchmarks_results/ampc.json",
    "bench_analyze": "docs/benchmarks_results/analyze.json",
    "bench_bound": "docs/benchmarks_results/bound.json",
    "bench_derive": "docs/benchmarks_results/derive.json",
    "bench_simulate": "docs/benchmarks_results/simulate.json",
    "bench_startup": "docs/benchmarks_results/startup.json",
    "machine": "docs/benchmarks_results/machine.json",
}

_SUB = re.compile(r"\{\{\s*([A-Za-z_]\w*)\s*\}\}")
#: A figure that looks measured: a decimal, or a number with a percent sign, a time unit or
#: "times" after it.
_MEASURED = re.compile(
    r"(?<![\w.\-])(\d+(?:,\d{3})*(?:\.\d+)?)(\s?(?:%|µs|us|ms|s|min|minutes|times|Hz)\b|\s?%)?")


class FactError(ValueError):
    """A fact that cannot be read from its record, or a page that names an unknown fact."""


@cache
def records() -> dict:
    """Every record of :data:`RECORDS`, loaded."""
    return {k: json.loads((ROOT / p).read_text(encoding="utf-8")) for k, p in RECORDS.items()}


def _definitions() -> tuple[dict, dict]:
    facts, allowed = {}, {}
    for path in sorted(FACTS.glob("*.toml")):
        data = tomllib.loads(path.read_text(encoding="utf-8"))
        unknown = set(data) - {"facts", "allowed", "page"}
        if unknown:
            raise FactError(f"{path.name}: unknown key(s) {sorted(unknown)}; valid: facts, "
                            "allowed, page")
        for name, spec in data.get("facts", {}).items():
            if name in facts:
                raise FactError(f"fact {name!r} is defined twice ({path.name} and "
                                f"{facts[name][0]})")
            facts[name] = (path.name, spec)
        allowed[data.get("page", path.stem + ".md")] = list(data.get("allowed", []))
    return facts, allowed


def _lookup(record: str, path: str):
    if record not in RECORDS:
        raise FactError(f"record {record!r} is not one of {sorted(RECORDS)}")
    value = records()[record]
    for part in path.split("."):
        try:
            value = value[int(part)] if isinstance(value, list) else value[part]
        except (KeyError, IndexError, ValueError, TypeError) as exc:
            raise FactError(f"{RECORDS[record]} has no {path!r} (at {part!r})") from exc
    return value


def value(name: str, spec: dict):
    """The raw value of one fact (before formatting)."""
    if "expr" in spec:
        env = {"r": records(), "median": statistics.median, "min": min, "max": max,
               "len": len, "sum": sum, "abs": abs, "round": round, "isinstance": isinstance,
               "str": str}
        try:
            v = eval(spec["expr"], {"__builtins__": {}, **env})  # noqa: S307 (the docs' own data)
        except Exception as exc:  # noqa: BLE001
            raise FactError(f"fact {name!r}: {spec['expr']!r} fails: {exc}") from exc
    elif "code" in spec:
        env: dict = {}
        try:
            exec(spec["code"], env)  # noqa: S102 (the docs' own definitions)
        except Exception as exc:  # noqa: BLE001
            raise FactError(f"fact {name!r}: its code fails: {exc}") from exc
        if "value" not in env:
            raise FactError(f"fact {name!r}: its code assigns no value")
        v = env["value"]
    elif "record" in spec and "path" in spec:
        v = _lookup(spec["record"], spec["path"])
    else:
        raise FactError(f"fact {name!r} needs record and path, expr, or code")
    if hasattr(v, "item") and not isinstance(v, int | float):  # a numpy scalar
        v = v.item()
    if isinstance(v, bool) or not isinstance(v, int | float):
        if "format" in spec:
            raise FactError(f"fact {name!r} is {v!r}, not a number")
        return v
    return v * spec.get("scale", 1)


@cache
def values() -> dict[str, str]:
    """Every fact's formatted value, by name."""
    facts, _ = _definitions()
    out = {}
    for name, (_, spec) in facts.items():
        v = value(name, spec)
        out[name] = format(v, spec.get("format", "g")) if isinstance(v, int | float) else str(v)
    return out


def render(text: str, where: str = "the template") -> str:
    """``text`` with every ``{{ NAME }}`` replaced by its fact."""
    vals = values()

    def sub(m):
        if m.group(1) not in vals:
            raise FactError(f"{where} names the unknown fact {m.group(1)!r}")
        return vals[m.group(1)]

    return _SUB.sub(sub, text)


def readme() -> str:
    """README.md as generated from its template."""
    return render(TEMPLATE.read_text(encoding="utf-8"), TEMPLATE.name)


def prose(text: str) -> str:
    """The prose of a markdown page: code blocks, inline code, maths, links' targets, MyST
    directives' options and comments taken out."""
    out, fence = [], None
    for line in text.splitlines():
        s = line.lstrip()
        m = re.match(r"(`{3,}|~{3,}|:{3,})", s)
        if m and (fence is None or s.startswith(fence)):
            fence = None if fence else m.group(1)
            if fence and fence.startswith(":"):  # a colon fence is prose (a note, a figure)
                fence = None
            continue
        if fence or s.startswith("%") or re.match(r":\w+:", s):
            continue
        out.append(line)
    t = "\n".join(out)
    t = re.sub(r"\$\$.*?\$\$", " ", t, flags=re.S)
    t = re.sub(r"\$[^$\n]+\$", " ", t)
    t = re.sub(r"``[^`]+``|`[^`\n]+`", " ", t)
    t = re.sub(r"\]\([^)]*\)", "]", t)
    t = re.sub(r"<[^>\s]+>", " ", t)
    t = re.sub(r"\{[a-z]+\}", "", t)
    return _SUB.sub(" ", t)


def unrecorded(text: str, allowed=()) -> list[str]:
    """The measured-looking figures of ``text``'s prose that are neither a ``{{ fact }}``
    nor one of ``allowed`` (literal strings, as written; each allows every occurrence)."""
    t = prose(text)
    for a in sorted(allowed, key=len, reverse=True):
        t = re.sub(r"(?<![\w.])" + re.escape(a) + r"(?![\w])", " ", t)
    out = []
    for m in _MEASURED.finditer(t):
        number, unit = m.group(1), m.group(2)
        if "." in number or unit:
            out.append(m.group(0).strip())
    return out


def pages() -> dict[str, Path]:
    """The pages held to the rule, by the name their facts file gives: README's template and
    every page of docs/ (the generated study pages excepted: they are written from records)."""
    out = {"README.md": TEMPLATE}
    out.update({p.name: p for p in sorted(HERE.glob("*.md"))})
    return out


def problems() -> list[str]:
    """Everything that breaks the rule, as readable lines: README out of date with its
    template, an unknown fact, a measured figure with no record."""
    out = []
    try:
        values()
        expected = readme()
    except FactError as exc:
        return [str(exc)]
    if README.read_text(encoding="utf-8") != expected:
        out.append("README.md differs from docs/facts/README.md.in rendered with its records: "
                   "edit the template, then run python docs/facts.py")
    _, allowed = _definitions()
    for name, path in pages().items():
        text = path.read_text(encoding="utf-8")
        try:
            render(text, name)
        except FactError as exc:
            out.append(str(exc))
        for fig in unrecorded(text, allowed.get(name, ())):
            out.append(f"{name}: {fig!r} is stated without a record (a fact in "
                       f"docs/facts/{Path(name).stem}.toml, or an allowed literal there)")
    return out


def write_readme() -> bool:
    """Write README.md from its template (atomically); whether it changed."""
    text = readme()
    if README.read_text(encoding="utf-8") == text:
        return False
    fd, tmp = tempfile.mkstemp(dir=ROOT, prefix=".README.", suffix=".tmp")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text)
    os.chmod(tmp, README.stat().st_mode & 0o777)
    os.replace(tmp, README)
    return True


if __name__ == "__main__":
    changed = write_readme()
    print("README.md written" if changed else "README.md is up to date")
    issues = problems()
    print("\n".join(issues) if issues else "every figure has its record")
    sys.exit(1 if issues else 0)
