"""ContactReplay: plays back a recorded sequence of contacts as a growing contact list."""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Context, LeafSystem

from vhdrake.core.contact import Contact, contacts_to_arrays


class ContactReplay(LeafSystem):
    """Source of contacts: at time t, outputs every given contact whose ``time`` ≤ t.

    Output ports:
        contacts: ``list[Contact]`` in W, ordered by time (a prefix of the recording).
    No state and no inputs; use it to replay recorded touches or to drive estimators in tests.
    """

    def __init__(self, contacts: list[Contact]):
        super().__init__()
        contacts_to_arrays(contacts)  # validates, naming the bad index
        self._contacts = sorted(contacts, key=lambda c: c.time)
        self._times = [c.time for c in self._contacts]
        self._port = self.DeclareAbstractOutputPort(
            "contacts", lambda: AbstractValue.Make([]), self._calc
        )

    def contacts_output_port(self):
        return self._port

    def _calc(self, context: Context, output: AbstractValue) -> None:
        t = context.get_time()
        k = sum(1 for s in self._times if s <= t + 1e-12)
        output.set_value(self._contacts[:k])
