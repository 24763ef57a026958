"""One sequence's frames decoded once for several jobs that track it in lockstep (`SharedFrames`): the
settings of a sweep, which start on one lane-scheduler call and step together."""
from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

__all__ = ["SharedFrames", "Consumer"]


class _Group:
    """One decoder (a FrameReader from frame `base` on) and the frames some consumers still need."""

    def __init__(self, reader: Iterator[np.ndarray], base: int, joinable: bool):
        self.reader, self.base, self.read = reader, base, base   # read: index of the reader's next frame
        self.buffer: list[tuple[np.ndarray, int]] = []   # (frame, damaged) of frames base .. read - 1
        self.members: dict[Consumer, int] = {}           # consumer -> index of its next frame
        self.end: int | None = None     # index at which the reader stopped
        self.error: tuple[int, Exception] | None = None   # (index, exception) the reader raised
        self.joinable = joinable        # new consumers may still join (so frame 0 on is kept)

    def trim(self) -> None:
        if self.joinable:
            return
        low = min(self.members.values(), default=self.read)
        if low > self.base:
            del self.buffer[:low - self.base]
            self.base = low


class SharedFrames:
    """One sequence's frames for the settings that track it.

    `consumer()` gives one frame iterator per job. Consumers that start reading before the first
    consumer of the current decoder has gone past frame `max_lag` share that decoder (each frame
    decoded once; the lane scheduler starts a sequence's settings on one call when it has lanes for
    all of them, and steps them in lockstep); a later consumer opens a decoder of its own, and a
    consumer that falls `max_lag` frames behind the one reading ahead is moved to a decoder of its own
    from where it is, so at most `max_lag` frames are held per decoder. Single-threaded (the lane
    scheduler's loop); decoding itself runs on the readers' pool."""

    def __init__(self, open_reader: Callable[[int], Iterator[np.ndarray]], max_lag: int = 8):
        self._open = open_reader          # start index -> frame iterator from that frame (has .damaged)
        self._max_lag = max(1, int(max_lag))
        self._latest: _Group | None = None
        self.readers_opened = 0

    def consumer(self) -> Consumer:
        return Consumer(self)

    def _new_group(self, start: int) -> _Group:
        self.readers_opened += 1
        return _Group(self._open(start), start, joinable=start == 0)

    def _join(self, consumer: Consumer) -> _Group:
        g = self._latest
        if g is None or not g.joinable or not g.members:
            g = self._latest = self._new_group(0)
        g.members[consumer] = 0
        return g

    def _next(self, consumer: Consumer, g: _Group) -> np.ndarray:
        """The next frame of `consumer`, a member of its group g."""
        pos = g.members[consumer]
        if pos == g.read:                          # this consumer reads ahead: decode the next frame
            if g.end is not None:
                raise StopIteration
            if g.error is not None:
                raise g.error[1]
            if g.joinable and g.read >= self._max_lag:    # late consumers now open decoders of their own
                g.joinable = False
            for other, other_pos in list(g.members.items()):
                if g.read - other_pos >= self._max_lag:   # too far behind: its own decoder from where it is
                    del g.members[other]
                    other.group = self._new_group(other_pos)
                    other.group.joinable = False
                    other.group.members[other] = other_pos
            g.trim()
            before = int(getattr(g.reader, "damaged", 0))
            try:
                frame = next(g.reader)
            except StopIteration:
                g.end = g.read
                raise
            except Exception as exc:
                g.error = (g.read, exc)
                raise
            g.buffer.append((frame, int(getattr(g.reader, "damaged", 0)) - before))
            g.read += 1
        elif g.error is not None and pos == g.error[0]:
            raise g.error[1]
        elif g.end is not None and pos == g.end:
            raise StopIteration
        frame, damaged = g.buffer[pos - g.base]
        g.members[consumer] = pos + 1
        g.trim()
        consumer.damaged += damaged
        return frame

    def _leave(self, consumer: Consumer) -> None:
        g = consumer.group
        if g is None or consumer not in g.members:
            return
        del g.members[consumer]
        if g.members:
            g.trim()
        else:
            close = getattr(g.reader, "close", None)
            if close is not None:
                close()
            g.buffer.clear()


class Consumer:
    """One job's frames (an iterator with .close() and .damaged, as a FrameReader)."""

    def __init__(self, share: SharedFrames):
        self.share = share
        self.group: _Group | None = None     # joined on the first frame read
        self.damaged = 0

    def __iter__(self) -> Consumer:
        return self

    def __next__(self) -> np.ndarray:
        if self.group is None:
            self.group = self.share._join(self)
        if self not in self.group.members:
            raise StopIteration                    # closed
        return self.share._next(self, self.group)

    def close(self) -> None:
        self.share._leave(self)
