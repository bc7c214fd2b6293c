"""Frames of a pass: clump poses (and chosen fields) every few samples, for export and replay.

A frame holds, for the recorded clumps in id order, the centre (float32) [m], the orientation
quaternion (w, x, y, z; float32) and the fields of ``recording.frames.fields``, with the tool's
origin [m] and the simulated time [s]. The clump templates (member offsets in the body frame
[m] and radii [m]) are stored once: a member's world position is ``centre + rotate(q, offset)``.
"""
import numpy as np

from soilbin.engine.state import ACTIVE


def coordination_numbers(scene):
    """Sphere-sphere contacts per body (n_bodies,), in current body order."""
    lst = scene.pairs
    n = lst.n[0]
    active = (lst.flags[:n] & ACTIVE) != 0
    body = scene.spheres.body
    ends = np.concatenate([body[lst.a[:n][active]], body[lst.b[:n][active]]])
    return np.bincount(ends, minlength=scene.n_bodies)


def recorded_bodies(scene, region):
    """Ids (m,) of the bodies whose centre lies in ``region`` ``(x0, x1, y0, y1, z0, z1)``
    [m] (all bodies when ``region`` is None), ascending."""
    pos = scene.bodies.pos[scene.body_order()]
    if region is None:
        return np.arange(scene.n_bodies)
    lo, hi = np.asarray(region[0::2]), np.asarray(region[1::2])
    return np.flatnonzero(np.all((pos >= lo) & (pos <= hi), axis=1))


def clump_templates(scene, ids):
    """``(member_body, offset, radius)`` of the members of bodies ``ids`` (m,): the index into
    ``ids`` of each member's body (k,), its offset in the body frame (k, 3) [m] and its radius
    (k,) [m], members in sphere-id order."""
    sp = scene.spheres
    spheres = scene.sphere_order()  # current index of each sphere id
    body_id = scene.bodies.ident[sp.body[spheres]]  # body id of each sphere id
    slot = np.full(scene.n_bodies, -1, np.int64)
    slot[ids] = np.arange(len(ids))
    keep = slot[body_id] >= 0
    return slot[body_id[keep]], sp.offset[spheres[keep]].copy(), sp.radius[spheres[keep]].copy()


class FrameRecorder:
    """Collects the frames of one pass (``cfg``: a ``recording.frames`` config).

    ``samples_per_frame``: a frame every this many samples (``cfg.interval`` rounded to whole
    samples of ``sample_time`` [s], at least one).
    """

    def __init__(self, scene, cfg, sample_time):
        self.fields = list(cfg.fields)
        self.samples_per_frame = max(1, int(round(cfg.interval / sample_time)))
        self.ids = recorded_bodies(scene, cfg.region)
        self.member_body, self.member_offset, self.member_radius = clump_templates(scene,
                                                                                    self.ids)
        self.series = {name: [] for name in self.names()}

    def names(self):
        return ["time", "tool_origin", "position", "orientation", *self.fields]

    def due(self, sample):
        """Whether the sample of index ``sample`` (0-based) ends with a frame."""
        return (sample + 1) % self.samples_per_frame == 0

    def record(self, scene, time):
        """Append a frame of ``scene`` at simulated time ``time`` [s]."""
        rows = scene.body_order()[self.ids]
        b = scene.bodies
        values = dict(time=time, tool_origin=scene.mesh.origin.copy(),
                      position=b.pos[rows].astype(np.float32),
                      orientation=b.quat[rows].astype(np.float32))
        if "velocity" in self.fields:
            values["velocity"] = b.vel[rows].astype(np.float32)
        if "angular_velocity" in self.fields:
            values["angular_velocity"] = b.angvel[rows].astype(np.float32)
        if "coordination" in self.fields:
            values["coordination"] = coordination_numbers(scene)[rows].astype(np.int16)
        for name in self.names():
            self.series[name].append(values[name])

    TEMPLATE = ("ids", "member_body", "member_offset", "member_radius")

    def state(self):
        """The recorded clumps, their templates and the frames so far as arrays (a
        checkpoint's part): ``{name: array}``, frames ``(n_frames, ...)``."""
        out = {name: np.asarray(v) for name, v in self.series.items()}
        out.update({name: getattr(self, name) for name in self.TEMPLATE})
        return out

    def restore(self, state):
        """Continue from :meth:`state` of an interrupted pass (its clumps, not those of the
        region now)."""
        for name in self.TEMPLATE:
            setattr(self, name, np.asarray(state[name]))
        self.series = {name: list(state[name]) for name in self.names()}

    def variables(self):
        """The frame variables of a run file: ``{name: (dims, array)}``."""
        s = self.state()
        out = dict(frame_time=(("frame",), s["time"]),
                   frame_tool_origin=(("frame", "xyz"), s["tool_origin"]),
                   frame_position=(("frame", "frame_body", "xyz"), s["position"]),
                   frame_orientation=(("frame", "frame_body", "wxyz"), s["orientation"]),
                   frame_body_id=(("frame_body",), self.ids),
                   member_body=(("member",), self.member_body),
                   member_offset=(("member", "xyz"), self.member_offset),
                   member_radius=(("member",), self.member_radius))
        for name in self.fields:
            dims = ("frame", "frame_body") + (("xyz",) if name.endswith("velocity") else ())
            out[f"frame_{name}"] = (dims, s[name])
        return out
