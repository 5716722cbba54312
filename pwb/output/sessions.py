"""TUIO session ids: one per appearance, unique across profiles, never reused in a run (output).

TUIO's session id names one *appearance* of one entity: a cursor that is lifted and put
down again is a new session, and a client may key anything on the id, across profiles
(reacTIVision and the TUIO 1.1 reference server draw every profile's ids from one
counter). The pipeline's own ids do not have these properties: a pointing ray's index is
reused by the next arm, a track id names the same object in ``2Dblb`` while it is
unknown and in ``2Dobj`` once recognised. :class:`SessionIds` maps ``(profile, key)`` to
ids from one counter; a key absent from a frame is retired, and comes back with a new id.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable


class SessionIds:
    """Session ids for TUIO from one counter, starting at ``start``.

    Examples
    --------
    >>> ids = SessionIds()
    >>> ids.assign("2Dcur", [0]), ids.assign("2Dobj", [0])
    ({0: 1}, {0: 2})
    >>> ids.assign("2Dcur", []), ids.assign("2Dcur", [0])  # lifted, put down again
    ({}, {0: 3})
    """

    def __init__(self, start: int = 1):
        self._next = int(start)
        self._live: dict[str, dict[Hashable, int]] = {}

    def assign(self, profile: str, keys: Iterable[Hashable]) -> dict[Hashable, int]:
        """Ids of the keys present this frame in ``profile``; keys absent are retired.

        Parameters
        ----------
        profile : str
            Any name of a set of entities (``"2Dobj"``, ``"2Dcur"``, ``"p3d"``, ...).
        keys : iterable of hashable
            The pipeline's ids of what is present this frame (track ids, ray slots).

        Returns
        -------
        dict
            key -> session id (a new one for a key not present in this profile's last call).
        """
        keys = list(keys)
        live = self._live.setdefault(profile, {})
        present = set(keys)
        for gone in [k for k in live if k not in present]:
            del live[gone]
        for k in keys:
            if k not in live:
                if self._next > 2**31 - 1:
                    raise OverflowError("TUIO session ids are int32 and the counter passed "
                                        "2**31 - 1; restart the run")
                live[k] = self._next
                self._next += 1
        return {k: live[k] for k in keys}

    def current(self, profile: str, key: Hashable) -> int | None:
        """The id ``key`` has now in ``profile`` (None when not present)."""
        return self._live.get(profile, {}).get(key)

    @property
    def issued(self) -> int:
        """How many ids were handed out so far."""
        return self._next - 1
