"""What every result records about where it came from: library versions, the device, memory."""

from __future__ import annotations

import importlib.metadata
import os
import platform
import resource

import jax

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
    """E.g. '1 x cpu:cpu (AMD EPYC 7B13, 2 cores)' or '1 x gpu:NVIDIA H100 80GB HBM3'."""
    devices = jax.devices()
    text = f"{len(devices)} x {devices[0].platform}:{devices[0].device_kind}"
    if devices[0].platform == "cpu":
        text += f" ({cpu_model()}, {len(os.sched_getaffinity(0))} cores)"
    return text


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
    stats = jax.devices()[0].memory_stats() or {}
    if "peak_bytes_in_use" in stats:
        return int(stats["peak_bytes_in_use"])
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024  # Linux: KiB
