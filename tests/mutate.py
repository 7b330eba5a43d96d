"""``make mutate``: plant plausible bugs one at a time; some test must kill each.

Each mutation is a textual edit of one source line of ``symbolic/`` (or of the parameter
wiring in ``codegen/``, or of the numbers ``runtime/`` computes: metrics, the criterion,
payload shapes, noise): a sign flipped, an index swapped, a frame forgotten, a term dropped
or doubled, the wrong parameter used. For each, in a scratch copy
of the repository (the working tree is never touched): apply it, regenerate the C
(``python -m codegen``), check that the generated code changed (else the mutation is
meaningless and reported ``NO EFFECT``), compile (``make lib``, ``-O1`` to save time), run
the relevant test files with ``pytest -x`` and record the first failing test. A mutation
of ``runtime/`` changes no C: it runs on the unmutated library, compiled once. A mutation
that no test kills is reported ``SURVIVED``; the exit code is 1 if any survived or had no
effect. Not part of ``make test`` (about 25 s per mutation here).

    python -m tests.mutate [--only NAME ...] [--list] [--jobs N]
"""

from __future__ import annotations

import argparse
import filecmp
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # for runtime.io.cli when run as a file
from runtime.io.cli import HelpFormatter, plain_help  # noqa: E402
from tests.mutations import MUTATIONS, Mutation  # noqa: E402


def _copy_tree(dest: Path) -> None:
    """The tracked and untracked-but-not-ignored files of the repository, into ``dest``."""
    files = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard"],
        cwd=ROOT, check=True, capture_output=True, text=True,
    ).stdout.split()  # fmt: skip
    for rel in files:
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)


def _run(cmd: list[str], cwd: Path, timeout: float = 900) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)


def _generate(
    work: Path, out: str, team: tuple[str, int] | None = None, adjoint: str | None = None
) -> None:
    cmd = [sys.executable, "-m", "codegen", "--out", out]
    if team is not None:
        cmd += ["--kind", team[0], "--agents", str(team[1])]
    if adjoint is not None:
        cmd += ["--adjoint", "--kind", adjoint]
    res = _run(cmd, work)
    if res.returncode:
        raise RuntimeError(f"codegen failed:\n{res.stderr[-2000:]}")


def _generated_sources(folder: Path, meta: bool = True) -> list[str]:
    """The C and headers that one codegen run writes: the library's and the packages'.

    Without ``meta``, not ``acm_meta.c``, whose source hash changes with any mutation of
    the hashed sources.
    """
    names = [p.name for p in folder.glob("*.c") if meta or p.name != "acm_meta.c"]
    names += [p.relative_to(folder).as_posix() for p in folder.glob("package/*/*.[ch]")]
    return sorted(names)


def _same_c(a: Path, b: Path, meta: bool = True) -> bool:
    """Whether the generated C in ``a`` and ``b`` is the same (``meta``: the hash too)."""
    names = _generated_sources(a, meta)
    return names == _generated_sources(b, meta) and all(
        filecmp.cmp(a / n, b / n, shallow=False) for n in names
    )


_FAILED = re.compile(r"^(?:FAILED|ERROR) (\S+)", re.MULTILINE)


#: Folders whose mutations change no generated C (the runtime's own numbers).
PYTHON_ONLY = ("runtime/",)


def _pytest(m: Mutation, work: Path) -> tuple[str, str]:
    res = _run(
        [sys.executable, "-m", "pytest", "-x", "-q", "-rfE", "-p", "no:cacheprovider", *m.tests],
        work,
    )
    if res.returncode == 0:
        return "SURVIVED", f"{' '.join(m.tests)} pass"
    hit = _FAILED.search(res.stdout)
    return "KILLED", f"by {hit.group(1) if hit else 'pytest (exit ' + str(res.returncode) + ')'}"


def _clean_library(work: Path, baseline: Path, jobs: int, state: dict) -> None:
    """The unmutated library in ``work`` (after C mutations regenerated it), compiled."""
    if state.get("clean"):
        return
    if not _same_c(work / "generated", baseline):
        _generate(work, "generated")
    res = _run(["make", "--no-print-directory", "-s", f"-j{jobs}", "lib", "OPT=-O1"], work)
    if res.returncode:
        raise RuntimeError(f"the unmutated library does not compile:\n{res.stderr[-2000:]}")
    state["clean"] = True


def run_mutation(
    m: Mutation, work: Path, baseline: Path, jobs: int, state: dict | None = None
) -> tuple[str, str]:
    """Apply ``m`` in ``work``, regenerate, compile, test; return ``(status, detail)``."""
    state = {} if state is None else state
    path = work / m.file
    original = path.read_text()
    if original.count(m.old) != 1:
        return "BAD", f"the text to replace occurs {original.count(m.old)} times in {m.file}"
    if m.file.startswith(PYTHON_ONLY):
        _clean_library(work, baseline, jobs, state)
        path.write_text(original.replace(m.old, m.new))
        try:
            return _pytest(m, work)
        finally:
            path.write_text(original)
    state["clean"] = False
    team_baseline = None
    if m.team is not None:  # the team library before the bug, to compare with
        team_baseline = work / f"baseline-{m.team[0]}-n{m.team[1]}"
        if not team_baseline.exists():
            _generate(work, str(team_baseline), m.team)
    adjoint_baseline = None
    if m.adjoint is not None:  # the gradient library before the bug
        adjoint_baseline = work / f"baseline-adjoint-{m.adjoint}"
        if not adjoint_baseline.exists():
            _generate(work, str(adjoint_baseline), adjoint=m.adjoint)
    path.write_text(original.replace(m.old, m.new))
    try:
        _generate(work, "generated")
        if m.adjoint is not None:
            gen = f"generated/adjoint/{m.adjoint}"
            _generate(work, gen, adjoint=m.adjoint)
            if _same_c(work / gen, adjoint_baseline, meta=False):
                return "NO EFFECT", "the generated C of the gradient library is unchanged"
            make = ["make", "--no-print-directory", "-s", f"-j{jobs}", "lib", f"GEN={gen}"]
            # GCC at -O1 warns that a scalar of CasADi's forward-mode code may be used
            # uninitialised where a one-element copy loop sets it (measured; -O2 does not)
            opt = "OPT=-O1 -Wno-error=maybe-uninitialized"
            if _run([*make, opt], work).returncode:
                return "KILLED", "by the C compiler"
        elif m.team is not None:
            kind, n = m.team
            folder = work / "generated" / "team" / f"{kind}-n{n}"
            _generate(work, str(folder), m.team)
            if _same_c(folder, team_baseline, meta=False):
                return "NO EFFECT", "the generated C of the team library is unchanged"
        elif _same_c(work / "generated", baseline, meta=False):
            return "NO EFFECT", "the generated C is unchanged"
        res = _run(["make", "--no-print-directory", "-s", f"-j{jobs}", "lib", "OPT=-O1"], work)
        if res.returncode:
            return "KILLED", "by the C compiler"
        return _pytest(m, work)
    finally:
        path.write_text(original)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(
        prog="python -m tests.mutate",
        description=plain_help(__doc__),
        formatter_class=HelpFormatter,
        epilog="exit codes: 0 every mutation killed; 1 one survived or had no effect; "
        "2 an unknown --only name",
    )
    parser.add_argument("--only", nargs="+", metavar="NAME", help="run only these mutations")
    parser.add_argument("--list", action="store_true", help="list the mutations and exit")
    parser.add_argument("--jobs", type=int, default=2, help="parallel compile jobs")
    args = parser.parse_args(argv)
    chosen = [m for m in MUTATIONS if not args.only or m.name in args.only]
    if args.list or not chosen:
        for m in MUTATIONS:
            print(f"{m.name:32s} {m.file:34s} {m.why}")
        return 0 if chosen else 2
    rows, bad = [], 0
    with tempfile.TemporaryDirectory(prefix="acm-mutate-") as tmp:
        work = Path(tmp) / "repo"
        _copy_tree(work)
        _generate(work, "baseline")
        print(f"{len(chosen)} mutations in a scratch copy ({work})", flush=True)
        state: dict = {}
        for m in chosen:
            start = time.perf_counter()
            status, detail = run_mutation(m, work, work / "baseline", args.jobs, state)
            took = time.perf_counter() - start
            bad += status != "KILLED"
            rows.append((m, status, detail, took))
            print(f"  {status:9s} {m.name:32s} {detail}  ({took:.0f} s)", flush=True)
    print("\n| mutation | file | planted bug | result |\n| --- | --- | --- | --- |")
    for m, status, detail, _ in rows:
        print(f"| `{m.name}` | `{m.file}` | {m.why} | {status.lower()} {detail} |")
    print(f"\n{len(rows) - bad} of {len(rows)} killed")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
