"""The device string names the CPU's vector ISA, since XLA:CPU's floats differ between ISAs."""

import os

from curious_bench import provenance
from curious_bench.provenance import cpu_vector_isa, device_description

AVX512_HOST = {"fpu", "sse4_2", "avx", "avx2", "avx512f", "avx512bw", "avx512vl"}
AVX2_HOST = {"fpu", "sse4_2", "avx", "avx2"}


def test_the_widest_isa_the_host_has_is_named():
    assert cpu_vector_isa(AVX512_HOST, "") == "AVX-512"
    assert cpu_vector_isa(AVX2_HOST, "--xla_force_host_platform_device_count=2") == "AVX2"


def test_an_xla_cap_below_the_host_is_named_with_the_host():
    assert (cpu_vector_isa(AVX512_HOST, "--xla_cpu_max_isa=AVX2")
            == "AVX2 (--xla_cpu_max_isa; host AVX-512)")
    assert cpu_vector_isa(AVX512_HOST, "--foo --xla_cpu_max_isa=avx") == \
        "AVX (--xla_cpu_max_isa; host AVX-512)"


def test_a_cap_at_or_above_the_host_changes_nothing():
    assert cpu_vector_isa(AVX2_HOST, "--xla_cpu_max_isa=AVX512") == "AVX2"
    assert cpu_vector_isa(AVX512_HOST, "--xla_cpu_max_isa=AMX_FP16") == "AVX-512"


def test_a_host_without_x86_vector_flags_names_none():
    assert cpu_vector_isa({"fp", "asimd", "sve"}, "") == ""


def test_this_machines_cpu_device_string_ends_in_its_isa():
    isa = cpu_vector_isa(provenance.cpu_flags(), os.environ.get("XLA_FLAGS", ""))
    text = device_description()
    assert text.endswith(f", {isa})" if isa else " cores)"), text
