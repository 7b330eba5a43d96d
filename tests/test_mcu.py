"""The controller package cross-compiled for a Cortex-M7 (``runtime/deploy/mcu.py``).

The stack bound comes from the linked image's disassembly; GCC's ``-fstack-usage`` frames
of the package's own functions are the independent reference for the frame reading.
Skipped without ``arm-none-eabi-gcc`` (``make mcu`` installs it; CI does).
"""

from __future__ import annotations

import shutil

import pytest

from runtime.deploy import mcu

pytestmark = pytest.mark.skipif(shutil.which(mcu.CC) is None, reason=mcu.INSTALL_HINT)


@pytest.fixture(
    scope="module", params=[(k, p) for k in mcu.KINDS for p in ("double", "float")], ids=str
)
def figures(request):
    return mcu.report(*request.param)


def test_the_frames_read_from_the_disassembly_are_gccs(figures):
    """Every package function in the image: the same frame as -fstack-usage reports."""
    assert len(figures["frames_gcc"]) >= 8
    assert figures["frames_disassembly"] == figures["frames_gcc"]


def test_no_heap_no_writable_data_and_a_bounded_stack(figures):
    """The design budget: .text <= 128 KB, stack <= 8 KB for every entry point, no heap
    (measured for the paper's: 24 KB .text, 2720 B (double) and 1792 B (float) for a step,
    libm's argument reduction included)."""
    assert figures["heap_symbols"] == []
    assert figures["package"]["data"] == figures["package"]["bss"] == 0
    assert figures["package"]["text"] <= 128 * 1024
    prefix = f"acm_{figures['kind']}"
    for entry, stack in figures["stack"].items():
        assert stack["unknown_frames"] == [], entry
        assert stack["bytes"] <= 8 * 1024, entry
    assert figures["stack"][f"{prefix}_step"]["chain"][:2] == [
        f"{prefix}_step",
        f"{prefix}_agent_fn",
    ]


def test_worst_depth_follows_the_deepest_callee():
    frames = {"a": 16, "b": 100, "c": 8, "d": 40}
    calls = {"a": {"b", "c"}, "b": set(), "c": {"d"}, "d": set()}
    assert mcu.worst_depth("a", frames, calls) == (116, ["a", "b"])
    calls["d"] = {"a"}
    with pytest.raises(mcu.ToolError, match="recursion"):
        mcu.worst_depth("a", frames, calls)


def test_frames_count_pushes_vpushes_and_sp_subtractions():
    text = (
        "00008000 <f>:\n"
        "    8000:\tstmdb\tsp!, {r4, r5, r6, r7, lr}\n"
        "    8004:\tvpush\t{d8-d11}\n"
        "    8008:\tsub.w\tsp, sp, #588\t@ 0x24c\n"
        "    800c:\tbl\t8100 <g>\n"
        "00008100 <g>:\n"
        "    8100:\tpush\t{r4, lr}\n"
        "    8102:\tsub\tsp, #8\n"
        "    8104:\tb.w\t8200 <h>\n"
        "00008200 <h>:\n"
        "    8200:\tmov\tsp, r3\n"
    )
    frames, calls, unknown = mcu.frames_and_calls(text)
    assert frames == {"f": 20 + 32 + 588, "g": 16, "h": 0}
    assert calls == {"f": {"g"}, "g": {"h"}, "h": set()}
    assert unknown == {"h"}
