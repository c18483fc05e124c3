"""The message layer's carriage of the coordination tables (docs/model.md, "Onboard autonomy").

Each aircraft's coordination table (:mod:`assembly.onboard.coordination`) travels in the
same packet as its state message: a table reaches a receiver exactly when that packet does,
so the [comms] loss, latency, jitter, outages, range and silence apply to it link by link,
and to every hop of a relayed report. :class:`TableRelay` keeps the tables sent at the last
H steps (H from :attr:`assembly.comms.Network.history_steps`) and, each step, hands every
receiver the tables of the packets it received in that step.

Without a network (a perfect one: ``[comms]`` perfect and no faults) there is no relay object;
the guidance then delivers every table to everyone in the step it is sent.
"""
from __future__ import annotations

import numpy as np

from assembly.comms import Network
from assembly.onboard.coordination import Inbox, broadcast_inbox

__all__ = ["TableRelay"]


class TableRelay:
    """Carries the coordination tables on a :class:`~assembly.comms.Network`.

    Call it once per guidance step, after that step's :meth:`Network.exchange`, with the
    tables to send; it returns the :class:`~assembly.onboard.coordination.Inbox` of that step.
    Tables are sent only in the steps it is called in (once the paths are allocated): a packet
    of a step without a table carries none.

    Parameters
    ----------
    network : Network
    n : int, number of aircraft
    n_fields : int, the length of one table entry
    """

    def __init__(self, network: Network, n: int, n_fields: int):
        if not isinstance(network, Network):
            raise ValueError(f"TableRelay network = {network!r}; expected an assembly.comms.Network")
        self.network = network
        H = network.history_steps
        self._ring = np.full((H, n, n, n_fields), np.nan)
        self._ring_step = np.full(H, -1, dtype=np.int64)  # the send step of each slot's tables
        self._seen = np.full((n, n), -1, dtype=np.int64)  # the newest send step already handed over

    def __call__(self, t_s: float, table: np.ndarray) -> Inbox:
        """The tables sent now (``table`` (N, N, F), copied) out; what reached each aircraft in."""
        net = self.network
        k = net.steps - 1  # this step's send step (exchange has run)
        H = self._ring.shape[0]
        self._ring[k % H] = table
        self._ring_step[k % H] = k
        held = net.delivered_send_steps()
        if held is None:
            self._seen[:] = k
            return broadcast_inbox(table)
        slot = held % H
        new = (held > self._seen) & (held >= 0) & (self._ring_step[slot] == held)
        np.maximum(self._seen, held, out=self._seen)
        return Inbox(self._ring, np.where(new, slot, -1).astype(np.int64), False)
