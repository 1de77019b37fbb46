"""What every result records about where it came from: library versions, the device, memory.

JAX is imported only where a device is asked about, so a parent process that must not start a
backend (benchmarks/env_throughput.py) can describe its CPU."""

from __future__ import annotations

import importlib.metadata
import os
import platform
import resource

LIBRARIES = ("curious-bench", "jax", "jaxlib", "brax", "mujoco", "mujoco-mjx", "flax", "optax",
             "orbax-checkpoint", "numpy")


def library_versions() -> dict[str, str]:
    out = {}
    for name in LIBRARIES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def device_description() -> str:
    """E.g. '1 x cpu:cpu (AMD EPYC 7B13, 2 cores, AVX-512)' or '1 x gpu:NVIDIA H100 80GB HBM3'.

    On a CPU the vector ISA is part of the device: XLA:CPU's floats differ between ISAs, so
    records are bitwise only between machines with the same one."""
    import jax

    devices = jax.devices()
    text = f"{len(devices)} x {devices[0].platform}:{devices[0].device_kind}"
    if devices[0].platform == "cpu":
        details = [cpu_model(), f"{len(os.sched_getaffinity(0))} cores"]
        isa = cpu_vector_isa(cpu_flags(), os.environ.get("XLA_FLAGS", ""))
        text += f" ({', '.join(details + ([isa] if isa else []))})"
    return text


# x86 vector ISAs from narrow to wide: (XLA's --xla_cpu_max_isa name, /proc/cpuinfo flag, label).
_X86_ISAS = (("SSE4_2", "sse4_2", "SSE4.2"), ("AVX", "avx", "AVX"), ("AVX2", "avx2", "AVX2"),
             ("AVX512", "avx512f", "AVX-512"))


def cpu_vector_isa(cpu_flags: set[str], xla_flags: str) -> str:
    """The widest x86 vector ISA XLA:CPU generates code for: the host's, capped by
    `--xla_cpu_max_isa` in `xla_flags`; '' where the host names none of them (not x86).

    Args:
      cpu_flags: the host's feature flags, as /proc/cpuinfo's `flags` line lists them.
      xla_flags: the XLA_FLAGS environment variable.
    """
    host = [i for i, (_, flag, _) in enumerate(_X86_ISAS) if flag in cpu_flags]
    if not host:
        return ""
    level = max(host)
    cap = next((f.split("=", 1)[1].upper() for f in xla_flags.split()
                if f.startswith("--xla_cpu_max_isa=")), None)
    if cap is None:
        return _X86_ISAS[level][2]
    # Caps wider than AVX512 (AVX512_VNNI, AMX, ...) are AVX-512 as far as this label goes.
    names = [name for name, _, _ in _X86_ISAS]
    cap_level = names.index(cap) if cap in names else len(names) - 1
    if cap_level >= level:
        return _X86_ISAS[level][2]
    return f"{_X86_ISAS[cap_level][2]} (--xla_cpu_max_isa; host {_X86_ISAS[level][2]})"


def cpu_flags() -> set[str]:
    """The host's CPU feature flags (/proc/cpuinfo); empty where it has none."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def peak_memory() -> int | None:
    """Bytes: the device's peak if it reports one, else the process's peak RSS."""
    import jax

    stats = jax.devices()[0].memory_stats() or {}
    if "peak_bytes_in_use" in stats:
        return int(stats["peak_bytes_in_use"])
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024  # Linux: KiB
