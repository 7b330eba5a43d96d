"""The mutation list of ``make mutate`` stays applicable as the code changes (fast; the
mutation run itself is not part of ``make test``)."""

from pathlib import Path

from tests.mutate import MUTATIONS

ROOT = Path(__file__).resolve().parent.parent


def test_every_mutation_applies_once_to_its_file():
    names = [m.name for m in MUTATIONS]
    assert len(names) == len(set(names))
    assert len([m for m in MUTATIONS if m.file.startswith("symbolic/")]) >= 20
    for m in MUTATIONS:
        text = (ROOT / m.file).read_text()
        assert text.count(m.old) == 1, m.name
        assert text.replace(m.old, m.new) != text, m.name
        for test in m.tests:  # a file, or one test of it (``file::name``)
            file, _, name = test.partition("::")
            assert (ROOT / file).is_file(), (m.name, test)
            function = name.split("[")[0]  # a parametrized case: its function
            assert not name or f"def {function}(" in (ROOT / file).read_text(), (m.name, test)
        if m.adjoint is not None:  # the gradient library whose C the bug changes
            from codegen.closed_loop import ADJOINT_KINDS

            assert m.adjoint in ADJOINT_KINDS and m.file.startswith("codegen/"), m.name
        if m.team is not None:  # the team library whose C the bug changes
            assert m.team[0] in ("team", "team_load_aware") and 2 <= m.team[1] <= 8
