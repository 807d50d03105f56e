"""The nominal copy's sensors: peak lateral deflection, axial compression over the Euler load
and the axial force against the rigid-body analysis, per solve."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import exudyn
import exudyn.itemInterface as ii
import numpy as np

from fem_core.mechanism import LINK_NAMES

from .model import FourBarModel
from .rigid import axial_force, rigid_state


class RunPeaks(Protocol):
    """What a run keeps of the peaks (benettin.GrowthRun; a protocol, so that this module does
    not import the one that imports it)."""

    peak_deflection: float
    peak_deflection_ratio: float
    peak_compression_ratio: float
    axial_force_deviation: float
    linear_stability: bool


@dataclass
class Peaks:
    """Peaks of the nominal copy over the samples of one solve; folded into a run's maxima."""

    deflection: float = 0.0
    deflection_ratio: float = 0.0
    compression_ratio: float = 0.0
    axial_force_deviation: float = 0.0
    deflection_by_link: dict = field(default_factory=dict)  # m, each flexible link's own peak (not folded)

    def fold_into(self, run: RunPeaks) -> None:
        run.peak_deflection = max(run.peak_deflection, self.deflection)
        run.peak_deflection_ratio = max(run.peak_deflection_ratio, self.deflection_ratio)
        run.peak_compression_ratio = max(run.peak_compression_ratio, self.compression_ratio)
        run.axial_force_deviation = max(run.axial_force_deviation, self.axial_force_deviation)


def euler_load(link, name: str) -> float:
    """Buckling load of a link with its end conditions in the mechanism: pinned-pinned
    (pi^2 EI / L^2) for coupler and rocker; clamped at the shaft and pinned at O23 for the crank
    (20.19 EI / L^2, the first root of tan(kL) = kL)."""
    factor = 20.190729 if name == "crank" else math.pi**2
    return factor * link.bending_stiffness / link.length**2


class Recorder:
    """Sensors on the nominal copy: positions of the flexible links' nodes and the axial force
    at their element midpoints, sampled ``samples`` times per revolution."""

    def __init__(self, model: FourBarModel):
        mbs = model.mbs
        self.model = model
        self.nodes, self.forces = {}, {}
        for name in LINK_NAMES:
            h = model.links[0][name]
            if h.rigid:
                continue
            self.nodes[name] = [
                mbs.AddSensor(
                    ii.SensorNode(
                        nodeNumber=n,
                        outputVariableType=exudyn.OutputVariableType.Position,
                        storeInternal=True,
                        writeToFile=False,
                    )
                )
                for n in h.nodes
            ]
            le = h.length / len(h.elements)
            self.forces[name] = [
                mbs.AddSensor(
                    ii.SensorBody(
                        bodyNumber=e,
                        localPosition=[model.beam.local_x(0.5, le), 0.0, 0.0],
                        outputVariableType=exudyn.OutputVariableType.ForceLocal,
                        storeInternal=True,
                        writeToFile=False,
                    )
                )
                for e in h.elements
            ]
        mbs.Assemble()

    def measure(self, linear_stability: bool) -> Peaks:
        """Peaks over the samples of the last solve (after a solver failure, the samples up to
        the failure)."""
        model, mbs = self.model, self.model.mbs
        mech, motion = model.mechanism, model.motion
        positions = {
            name: np.array([mbs.GetSensorStoredData(s) for s in sensors]) for name, sensors in self.nodes.items()
        }  # (nodes, samples, 4): t, x, y, z
        forces = {
            name: np.array([mbs.GetSensorStoredData(s)[:, 1] for s in sensors]) for name, sensors in self.forces.items()
        }  # (elements, samples)
        times = next(iter(positions.values()))[0, :, 0] if positions else []
        peaks = Peaks()
        for j, t in enumerate(times):
            state = rigid_state(mech, model.phi2 + motion.angle(float(t)))
            rate2 = motion.rate(float(t)) ** 2
            for name, pos in positions.items():
                link = getattr(mech, name)
                # bending deflection: distance of the nodes from the chord through the link's ends
                xy = pos[:, j, 1:3]
                chord = xy[-1] - xy[0]
                normal = np.array([-chord[1], chord[0]]) / math.hypot(chord[0], chord[1])
                lateral = float(np.max(np.abs((xy - xy[0]) @ normal)))
                peaks.deflection = max(peaks.deflection, lateral)
                peaks.deflection_by_link[name] = max(peaks.deflection_by_link.get(name, 0.0), lateral)
                peaks.deflection_ratio = max(peaks.deflection_ratio, lateral / link.length)
                f = forces[name][:, j]
                peaks.compression_ratio = max(
                    peaks.compression_ratio, max(0.0, -float(np.min(f))) / euler_load(link, name)
                )
                if linear_stability:  # the straight solution carries the rigid-body axial force
                    x = (np.arange(f.size) + 0.5) * link.length / f.size
                    rigid = rate2 * axial_force(mech, state, name, x)
                    scale = max(float(np.max(np.abs(rigid))), 1e-300)
                    peaks.axial_force_deviation = max(
                        peaks.axial_force_deviation, float(np.max(np.abs(f - rigid))) / scale
                    )
        return peaks


def measure_quietly(recorder: Recorder, run: RunPeaks) -> None:
    """The peaks up to a solver failure, if the sensors recorded any."""
    try:
        recorder.measure(run.linear_stability).fold_into(run)
    except Exception:  # noqa: BLE001 - a failed solve may leave no samples; the failure is reported anyway
        pass
