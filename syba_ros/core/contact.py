"""The times to contact the motion in a box allows: what the cues measure, the events read."""
from dataclasses import dataclass


@dataclass(frozen=True)
class ContactTimes:
    """
    The times to contact the motion in a box allows, s: one fitted expansion's bounds.

    ``soonest``: ``expansion_k`` standard errors above its rate, ``latest``: as many below
    (inf: not closing in even so, or the points that follow it span too little of the box to
    be its own); both nan when the motion cannot say (``UNKNOWN_CONTACT``).
    """

    soonest: float
    latest: float


UNKNOWN_CONTACT = ContactTimes(float('nan'), float('nan'))
