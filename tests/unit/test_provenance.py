"""The run record's machine description: the ISA level from cpuinfo flags, the recorded keys."""

import json

import pytest

from planners.evaluation.provenance import NUMERIC_PACKAGES, isa_level, provenance

V1 = "fpu de tsc msr cx8 cmov mmx fxsr sse sse2 syscall nx lm"
V2 = V1 + " pni ssse3 cx16 sse4_1 sse4_2 popcnt lahf_lm"
V3 = V2 + " fma movbe xsave avx f16c abm bmi1 avx2 bmi2"
V4 = V3 + " avx512f avx512dq avx512cd avx512bw avx512vl"


@pytest.mark.parametrize(("flags", "level"), [
    (V1, "x86-64-v1"),
    (V2, "x86-64-v2"),
    (V3, "x86-64-v3"),
    (V4, "x86-64-v4"),
    (V3.replace(" fma", ""), "x86-64-v2"),  # AVX2 without FMA is no v3
    (V4.replace(" avx512vl", ""), "x86-64-v3"),  # Xeon Phi: AVX-512F without VL
    (V4.replace(" popcnt", ""), "x86-64-v1"),  # the levels are cumulative
    ("fp asimd evtstrm aes pmull sha1 sha2 crc32", None),  # an ARM CPU
    ("", None),
])
def test_isa_level_of_cpuinfo_flags(flags, level):
    assert isa_level(flags) == level
    assert isa_level(flags.split()) == level


def test_provenance_names_cpu_target_and_every_numeric_package():
    info = provenance()
    assert set(info) == {"cpu", "isa_level", "cores", "numba_target", "python", "glibc",
                         "packages", "environment"}
    assert set(info["packages"]) == set(NUMERIC_PACKAGES)
    assert info["packages"]["numpy"] and info["packages"]["numba"]
    assert info["cpu"] and info["numba_target"]
    json.dumps(info)  # a run record is JSON


def test_provenance_records_a_variable_that_changes_code_paths(monkeypatch):
    monkeypatch.setenv("NPY_DISABLE_CPU_FEATURES", "X86_V4")
    assert provenance()["environment"]["NPY_DISABLE_CPU_FEATURES"] == "X86_V4"
