"""Regenerate the golden monitor traces: python -m tests.stl.golden.regenerate

Each file holds, for one benchmark formula and a fixed seeded trace, the online verdict after
every sample and the streamed robustness signal. Review the diff before committing: a change
here is a change of the monitors' observable behaviour.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from stepstl.stl import parse
from stepstl.stl.monitor import Monitor, SignalMonitor

HERE = Path(__file__).parent
FORMULAS = {
    "F1": "G[0,10](x > 0)",
    "F2": "F[0,50](x > 0.5)",
    "F3": "G[0,100]((x > -1) -> F[0,20](y > 0))",
    "F4": "(x > 0) U[0,30] (y > 0.5)",
    "F5": "G[0,200] F[0,10] (x > 0)",
    "F6": "G[0,50](((x > 0.5) & (y < 0.2)) -> F[5,15](G[0,5](y > -0.5) | ((x < 0) U[0,10] (y > 1))))",
}
N = 240


def trace() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(2026)
    t = np.arange(N)
    # slow waves plus noise, rounded so that the file is exact and readable
    x = np.round(np.sin(t / 9.0) + 0.3 * rng.standard_normal(N), 3)
    y = np.round(np.cos(t / 13.0) + 0.3 * rng.standard_normal(N), 3)
    return {"x": x, "y": y}


def encode(value: float) -> float | str:
    return value if math.isfinite(value) else ("inf" if value > 0 else "-inf")


def run(text: str) -> dict:
    phi = parse(text)
    data = trace()
    monitor, stream = Monitor(phi), SignalMonitor(phi)
    verdicts, signal = [], []
    for k in range(N):
        sample = {"x": float(data["x"][k]), "y": float(data["y"][k])}
        v = monitor.update(sample)
        verdicts.append([encode(v.rho_lo), encode(v.rho_hi), v.status.value])
        out = stream.update(sample)
        if out is not None:
            signal.append(encode(out))
    signal.extend(encode(float(v)) for v in stream.finish())
    return {"formula": text, "samples": N, "verdicts": verdicts, "signal": signal}


def main() -> None:
    for name, text in FORMULAS.items():
        (HERE / f"monitor_{name}.json").write_text(json.dumps(run(text)) + "\n")


if __name__ == "__main__":
    main()
