"""
Rear-end replays of forward-collision-warning tests, with exact geometry.

The car-to-car rear cases of the FCW test protocols, driven in the synthetic road scene.
See docs/monitoring.md, "Evaluation (`syba_ros bench monitor`)".
"""
from dataclasses import dataclass

import numpy as np

from .scene import Scene, SIZE, Trajectory

CASES = ('stationary', 'slower', 'braking', 'same_speed')
SLOWER_KMH = 20.0
BRAKING_GAP_M = 40.0
BRAKING_DECELERATION = 4.0  # m/s^2
BRAKING_AFTER_S = 1.0
CONTROL_GAP_M = 30.0


@dataclass(frozen=True)
class RearEnd:
    case: str
    ego_kmh: float
    fps: float
    trajectory: Trajectory  # the lead car's rear relative to the camera, per frame
    ttc_s: np.ndarray  # (frames,) true time to contact, s (inf: not closing)

    @property
    def frames(self) -> int:
        return len(self.ttc_s)

    @property
    def ego_m_per_frame(self) -> float:
        return self.ego_kmh / 3.6 / self.fps

    def scene(self, size=SIZE) -> Scene:
        """
        Return the synthetic road scene that films this replay (the lead car's scenario).

        ``size``: (width, height) of its frames, px; the field of view is the same at any size.
        """
        return Scene('slowing_ahead', size=size, frames=self.frames, fps=self.fps,
                     ego_speed=self.ego_m_per_frame, trajectory=self.trajectory)


def rear_end(case: str, ego_kmh: float, fps: float = 25.0, start_ttc_s: float = 5.0,
             end_gap_m: float = 4.0, control_s: float = 4.0) -> RearEnd:
    """
    Return one replay of ``case`` with the ego at ``ego_kmh``.

    The three car-to-car rear cases of the FCW test protocols (Euro NCAP AEB car-to-car, the US
    NCAP FCW confirmation test), driven in the synthetic road scene (``sim.scene``): the ego car
    at a constant ``ego_kmh`` towards a lead car in its lane that is

    * ``stationary``: stopped;
    * ``slower``: driving at a constant 20 km/h;
    * ``braking``: driving at the ego's speed 40 m ahead, then braking at 4 m/s^2 to a stop;

    and a control, ``same_speed``: the lead car 30 m ahead at the ego's speed, which no warning
    may flag as closing in. A case starts ``start_ttc_s`` before contact (``braking``: 1 s
    before the lead brakes) and ends when the gap is ``end_gap_m`` (the ego's bonnet) or, for
    the control, after ``control_s``. The truth per frame is the gap and the time to contact at
    the current speeds, gap / closing speed (inf when not closing), as the protocols time a
    warning.
    """
    if case not in CASES:
        raise ValueError(f'unknown rear-end case {case!r}; expected one of {", ".join(CASES)}')
    ego = ego_kmh / 3.6
    dt = 1.0 / fps
    if case == 'stationary':
        lead, gap = 0.0, ego * start_ttc_s
    elif case == 'slower':
        lead = SLOWER_KMH / 3.6
        gap = (ego - lead) * start_ttc_s
    else:
        lead, gap = ego, (BRAKING_GAP_M if case == 'braking' else CONTROL_GAP_M)
    gaps, ttcs = [], []
    limit = int(round(control_s * fps)) if case == 'same_speed' else None
    t = 0.0
    while gap > end_gap_m and (limit is None or len(gaps) < limit):
        closing = ego - lead
        gaps.append(gap)
        ttcs.append(gap / closing if closing > 1e-9 else np.inf)
        if case == 'braking' and t >= BRAKING_AFTER_S:
            lead = max(lead - BRAKING_DECELERATION * dt, 0.0)
        gap -= (ego - lead) * dt
        t += dt
    z_rear = np.asarray(gaps)
    return RearEnd(case, ego_kmh, fps, Trajectory('slowing_ahead', np.zeros(len(z_rear)), z_rear),
                   np.asarray(ttcs))
