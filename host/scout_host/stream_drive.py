"""`scout-host run` with a trajectory longer than the firmware's store: streamed (link/stream.py).

The mode is the run's own choice (`choose_mode`): a plan that fits the firmware's trajectory
capacity (SCOUT_STATUS.traj_capacity, 64) and SCOUT_TRAJ_ITEM's uint16 times (65.535 s) is
uploaded whole before START, as before; a longer one is streamed: the queue is filled before
START and kept filled while the motion runs. Every point is checked before it is sent (the
firmware's soft limits, the servos' speed), and a refused one stops the stream there with its
index and time. The run folder gets stream.csv (every SCOUT_STREAM_ACK: queue depth, free slots,
underruns over time) and the summary a "stream" section.
"""
from __future__ import annotations

import numpy as np

from .link.contract import firmware_soft_limits
from .record import LineCsv
from .runner import Runner, RunFailed

UPLOAD_MS_MAX = 65535           # SCOUT_TRAJ_ITEM.t_ms
STREAM_COLUMNS = ["host_time_s", "result", "next_seq", "depth", "free", "underruns"]


def choose_mode(count: int, end_ms: float, capacity: int) -> str:
    return "upload" if count <= capacity and end_ms <= UPLOAD_MS_MAX else "stream"


class StreamingRunner(Runner):
    """Runner whose main phase streams: load() opens and fills the queue, every poll services
    it. Other phases (the approach move) upload as before."""

    def __init__(self, session, recorder, say, out_dir, robot):
        super().__init__(session, recorder, say)
        from .plan import speed_capacity
        self.out_dir = out_dir
        self.prm = {}                   # the firmware's parameters, once read
        self.stream_main = False        # choose_mode said "stream"
        self.speed_cap = np.tile(speed_capacity(robot), len(robot.arms))
        self.streamer = None
        self.csv = None

    def load(self, enc, phase: str):
        if phase != "main" or not self.stream_main:
            return super().load(enc, phase)
        from .link.stream import PointCheck, Streamer, StreamRefused, points_of
        lims = firmware_soft_limits(self.prm)   # a limit not read: the int16 angle's +-pi
        lo = [-np.pi if lim.lo is None else lim.lo for lim in lims]
        hi = [np.pi if lim.hi is None else lim.hi for lim in lims]
        self.csv = LineCsv(self.out_dir / "stream.csv", STREAM_COLUMNS)
        def log(now, ack, acked):
            self.csv.row([f"{self.rec.elapsed():.4f}", ack.result, acked, ack.depth, ack.free,
                          ack.underruns])
        st = self.streamer = Streamer(self.link, points_of(enc), ff_scale=enc.ff_scale,
                                      check=PointCheck(lo, hi, self.speed_cap), on_ack=log)
        try:
            st.open()
            st.fill()
        except StreamRefused as e:
            raise RunFailed("stream_refused", f"{e}; nothing was started") from None
        self.rec.event(f"{phase}: stream {st.id} open, {st.acked} of {len(st.points)} points "
                       f"queued before START")
        return _StreamLoad(st.id, len(st.points), st)

    def poll(self, timeout: float = 0.05) -> list:
        msgs = super().poll(timeout)
        st = self.streamer
        if st is not None and self.started and not st.all_acked:
            if st.stats.t_start is None:
                st.stats.t_start = self.link.now()
            from .link.stream import StreamRefused
            try:
                st.service(msgs)
            except StreamRefused as e:
                raise RunFailed("stream_refused", f"{e}; nothing after it was sent, the robot "
                                "held the point before it") from None
        elif st is not None:
            st.service(msgs)            # late ACKs: depth and underruns to the end
        return msgs

    def close(self) -> None:
        if self.csv is not None:
            self.csv.close()


class _StreamLoad:
    """What drive() reports of the load step (the upload's fields, for a stream)."""

    def __init__(self, traj_id, count, streamer):
        self.traj_id, self.count, self.streamer = traj_id, count, streamer
        self.crc, self.seconds, self.retries, self.requests = 0, 0.0, 0, 0


def stream_summary(runner, duration_s: float, baud: int) -> dict:
    st = runner.streamer
    if st is None:
        return {}
    d = st.stats.as_dict()
    span = max(duration_s, 1e-9)
    d["link_share"] = round(d["bytes_sent"] / (baud / 10.0 * span), 4)
    d["points_taken"] = st.acked
    return d
