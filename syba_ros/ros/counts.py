"""
A node's counters, by kind: what it handled, rejected, dropped and restarted on.

The health report and the node's stopping line read the kinds directly, never parsing key names
back. See docs/reliability.md, "Health diagnostics (`/diagnostics`)".
"""
from collections import Counter


class NodeCounts:
    """
    A node's counts since the start.

    Messages handled (by name), rejected as bad input (by topic), dropped (by reason), stream
    restarts (by reason) and failed callbacks outside the guard. Pure Python, so it is tested
    without a graph.
    """

    KINDS = ('handled', 'rejected', 'dropped', 'restarts')
    # how each kind's keys read in the stopping line: "skipped image: 2, restart stamp_jump: 1"
    LABELS = {'handled': '', 'rejected': 'skipped ', 'dropped': 'dropped ',
              'restarts': 'restart '}

    def __init__(self):
        self.handled, self.rejected = Counter(), Counter()
        self.dropped, self.restarts = Counter(), Counter()
        self.callback_errors = 0

    def copy(self) -> 'NodeCounts':
        copied = NodeCounts()
        for kind in self.KINDS:
            getattr(copied, kind).update(getattr(self, kind))
        copied.callback_errors = self.callback_errors
        return copied

    def since(self, earlier: 'NodeCounts') -> 'NodeCounts':
        """Return the counts added after ``earlier`` (a copy taken then)."""
        added = self.copy()
        for kind in self.KINDS:
            getattr(added, kind).subtract(getattr(earlier, kind))
        added.callback_errors -= earlier.callback_errors
        return added

    def summary(self) -> str:
        """Every non-zero count as ``label: n``, sorted by label; '' when there is none."""
        entries = sorted([(f'{self.LABELS[kind]}{key}', n) for kind in self.KINDS
                          for key, n in getattr(self, kind).items() if n]
                         + ([('callback errors', self.callback_errors)]
                            if self.callback_errors else []))
        return ', '.join(f'{label}: {n}' for label, n in entries)
