"""The tracker's API: ``Tracker(config).step(measurements) -> Posture``, one call per frame.

The tracker holds the body model and each limb's pose (world <- limb) from the last frame;
each fit starts from those poses moved on by ``prediction`` times each limb's last motion.
Before the first frame in which a person is found it outputs empty postures. Between frames
the model may be replaced (``tracker.model = ...``: a new scale, a resized, added or removed
limb); limbs kept keep their orientation and are re-seated on their parents.

A limb is lost after ``lost_frames`` consecutive frames in which its data correspondences
weigh less than ``lost_min_weight`` in all (a ToF point weighs 1, a face ray 30), their
residual exceeds ``lost_residual``, or more than ``limb_free_share`` of its sensor-facing
surface is free space the sensors saw through (``evidence``). Where a limb and everything below it are lost
(``reseat_lost``), the limb is put back on its parent in the rest posture, where its data will
reappear when the person lowers the limb; a limb still held by data further down (a forearm
followed by a hand tracker in 2D) is left where the bands put it. Nor is a limb re-seated where
the sensor sees through its rest posture (more of its surface there in free space than on data)
while it is out of sight where it is: arms raised above the view stay raised. When the whole body is lost,
automatic initialisation restarts the search.

A limb chain (arm, leg) can also lie on another limb's data: an arm folded onto the chest
takes the torso's points and passes every per-limb test. Each frame the chains are judged
by the truncated least-squares cost of the person's points and re-seated where a trial
posture explains more (``recovery``, ``limb_recovery_*``). A part whose rest on the torso lies
above or below every view and that explains nothing of its own is held at rest on the torso
(``out_of_view_rest``): a head above the view would otherwise slide onto the shoulders. A leg
folded up into the view onto the torso's data is put back the same way. Each leg's knee points
forward: a leg turned about its own hip-ankle line past the hip's rotation range
(``hip_rotation_deg``) is turned back to it.

The whole body is checked too, each frame (``evidence``): the fraction of the body points in
the model's whole-body box that it explains times the fraction of its sensor-facing surface that has data rather than free
space. A model scoring below ``loss_min_score`` for ``loss_frames`` frames in a row has lost
the person: the frame gives no joints and the search starts again, so that a track never
settles on the room.

A limb is seen or it is not; a leg below the view (a person close to the robot) or hidden has
no data to say where it is. A standing, walking or sitting person's feet are on the floor, so
each ankle whose leg data did not hold in the last frame is held, with
``floor_contact_weight``, where a standing person's is: on the floor (``Measurements.floor``,
else z = 0) below its hip, rather than left where the last fit put it to drift.

Depth alone hardly tells a person's front from their back (the model is symmetric front to
back), nor does it hold the torso's turn about the vertical well while the legs swing. People
walk forward, so the walking direction does: where the torso moves at least
``heading_min_speed`` over ``heading_window_s`` and now, the same way (its path's stamps in
either time direction, so a tracker stepping backwards through the batch reads the same walk;
the velocity now is the derivative at the newest stamp of the least-squares
constant-acceleration path, ``heading_path_order``: the mean over the window is a quarter
second late, 20-45 degrees behind a walker on a curve), a model facing more than
``heading_tolerance_deg`` off the motion is turned toward it about the vertical through the
torso by ``heading_gain`` of the excess for the next frame, and a model facing against the
motion (more than 120 degrees off) is turned round at once: that only swaps its left and right.
Where the torso walks, each fit also starts with the torso moved on by its mean velocity
over the window, the other limbs hanging from it (``walk_prediction``), rather than half the
last frame's motion.
A walker's feet never cross the midline: where the fit's ankles cross (each leg on the other
leg's data, as the legs pass each other), each leg is re-aimed at the other's foot and the
trial kept where it explains the person as well (``walk_uncross_legs``). A walk, like a face
seen squarely, confirms the facing: a walker who stops keeps facing where they walked.
Where it does not walk, a face seen says more: a confident face ray meeting the back of the head
of a torso facing more than 120 degrees away from its camera puts the face's skin on the back of
the head, and the model is turned round; walking, the walking direction overrules it (a skin
blob labelled the face may be the back of a head or a neck). A face seen squarely on the model's
face confirms its facing: from there the facing is tracked, and what skin is seen of a person
turning their back (the nape, the neck) turns nothing round; a turn round by another rule makes
the facing a guess again. Every ``facing_trial_frames`` the turned-round model is tried on the
data (``recovery.try_turned_round``) while the torso does not walk.

The start takes the person nearest the sensor; a start made before that person came into view
is on someone else. Each frame (``nearer_person``) the body points outside the model's box and
nearer the sensor than its torso are searched for a start, and one found takes the track over.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from voodoo_cli.config import Config
from voodoo_cli.errors import VoodooError
from voodoo_cli.recording.frames import Transform
from voodoo_cli.skeleton import JOINT_NAMES
from voodoo_cli.tracker.body_size import BodySizeEstimator, seen_above
from voodoo_cli.tracker.evidence import (ErrorModel, Evidence, gather_evidence, limb_free_space,
                                         limb_in_view, range_images, thinned, within_box)
from voodoo_cli.tracker.initialise import (Start, find_start, seen_past, start_among,
                                           start_from_config, start_from_face_ray)
from voodoo_cli.tracker.joints import Bands
from voodoo_cli.tracker.loop import KINDS, FrameInput, check_config, fit_frame
from voodoo_cli.tracker.measurements import Measurements, PointRelations
from voodoo_cli.tracker.model import (BodyModel, rotation_from_vector, rotation_vectors,
                                      rotation_z, rotations_from_vectors)
from voodoo_cli.tracker.recovery import (check_chain, chains, face_confirms_facing,
                                         faces_away_from_face, needed_gain,
                                         partners, person_points, recover_chain,
                                         surface_distances, trial_baseline, try_turned_round,
                                         turned_round)

INITIALISATIONS = ("auto", "config")
#: The model points a person stands on, and the hip above each.
_HIP_OF = {"l_ankle": "l_hip", "r_ankle": "r_hip"}
#: A model facing further than this from the walking direction faces against it: turned round.
_AGAINST_MOTION_DEG = 120.0
_KIND_NAMES = np.array(KINDS)


@dataclass(frozen=True)
class LimbFit:
    """How well one limb fitted: data correspondences used, their weighted RMS distance in
    metres (NaN without data), and whether the limb is lost."""

    n_points: int
    residual: float
    lost: bool


@dataclass
class PostureCorrespondences:
    """The correspondences of the last iteration, for drawing: ``data`` and ``model`` (M, 3)
    world metres, ``limb`` (M,) index into ``Tracker.model.names``, ``kind`` (M,) strings in
    free, body, limb, point, line, band."""

    data: np.ndarray
    model: np.ndarray
    limb: np.ndarray
    kind: np.ndarray


@dataclass
class Posture:
    """The tracker's result for one frame (all positions world metres).

    ``limb_poses`` world <- limb by limb name; ``joints`` the contract joints of
    ``voodoo_cli.skeleton.JOINT_NAMES`` (3,) (a joint on two limbs: the mean of both limbs'
    points); ``points`` every joint and feature point. Empty dicts before initialisation and
    where the person is lost. ``score`` the whole-body check (explained x surface support, NaN:
    not checked), ``evidence`` what it rests on, ``took_over`` whether the track began in this
    frame on a person nearer than the one tracked.
    """

    stamp: float
    limb_poses: dict[str, Transform] = field(default_factory=dict)
    joints: dict[str, np.ndarray] = field(default_factory=dict)
    points: dict[str, np.ndarray] = field(default_factory=dict)
    fits: dict[str, LimbFit] = field(default_factory=dict)
    iterations: int = 0
    converged: bool = False
    correspondences: PostureCorrespondences | None = None
    score: float = float("nan")
    evidence: Evidence | None = None
    #: this frame's track replaced a track on someone (or something) farther (``nearer_person``)
    took_over: bool = False

    @property
    def initialised(self) -> bool:
        return bool(self.limb_poses)


class Tracker:
    """VooDoo: fits the body model to each frame's measurements (section IV)."""

    def __init__(self, config: Config):
        check_config(config.tracker)
        if config.tracker.initialisation not in INITIALISATIONS:
            raise VoodooError(f"tracker.initialisation must be one of {', '.join(INITIALISATIONS)},"
                              f" not {config.tracker.initialisation!r}")
        t = config.tracker
        for key in ("init_retry_frames", "loss_frames", "init_refine_best", "init_min_points"):
            if getattr(t, key) < 1:
                raise VoodooError(f"tracker.{key} must be at least 1")
        if not t.init_arm_raises or not t.init_facings_deg:
            raise VoodooError("tracker.init_arm_raises and init_facings_deg need at least one value each")
        if t.backward_max_frames < 0:
            raise VoodooError("tracker.backward_max_frames must not be negative")
        if t.floor_contact_weight < 0:
            raise VoodooError("tracker.floor_contact_weight must not be negative")
        if t.heading_window_s <= 0 or not 0.0 <= t.heading_gain <= 1.0:
            raise VoodooError("tracker.heading_window_s must be positive and heading_gain in [0, 1]")
        if t.heading_path_order not in (1, 2):
            raise VoodooError("tracker.heading_path_order must be 1 or 2")
        self.config = config.tracker
        self._model = BodyModel.from_config(config.model)
        self._bands = Bands.of(self._model)
        self.rotation: np.ndarray | None = None  #: (L, 3, 3) world <- limb, None before start
        self.translation: np.ndarray | None = None  #: (L, 3)
        self._bad_frames = np.zeros(len(self._model.names), dtype=int)
        #: frames in a row each limb was in free space (apart: such a limb is still held by data,
        #: so its motion still predicts; a limb lagging a swinging leg is briefly in free space)
        self._free_frames = np.zeros(len(self._model.names), dtype=int)
        self._bad_body_frames = 0  #: frames in a row in which the model did not explain the person
        #: frames each limb chain waits before it is tried elsewhere again (``recovery``)
        self._chain_wait: dict[int, int] = {}
        self._chain_failures: dict[int, int] = {}  #: trials in vain in a row per chain
        self._facing_wait = 0  #: frames until the turned-round model is tried again
        #: a face seen squarely on the model's face since the start and the last turn round:
        #: the facing is tracked from there, and a face ray no longer turns the model round
        self._face_confirmed = False
        self._views: list = []  #: the last frame's range images (the whole-body check's)
        #: (model, its standing rest posture at the origin): the floor contact's ankle height
        self._standing: tuple | None = None
        self._search_wait = 0  #: frames to skip before the next search for the person
        self._nearer_wait = 0  #: frames to skip before the next search for a nearer person
        self._nearer_failures = 0  #: such searches in vain in a row
        #: the poses of the frame before the last (None: no motion known yet)
        self._previous: tuple[np.ndarray, np.ndarray] | None = None
        #: (stamp, torso origin x, y) of the last frames, for the walking direction
        self._path: deque[tuple[float, float, float]] = deque()
        #: the torso walked in the last frame: its direction of travel says where it faces
        self._walking = False
        #: (2,) its horizontal velocity over the walking window then, m/s (None: not walking)
        self._walk_velocity: np.ndarray | None = None
        #: CPU seconds per loop stage of the last frame (for the benchmark)
        self.last_seconds: dict[str, float] = {}
        #: the person's own proportions, learnt from the fitted frames
        self.body_size = BodySizeEstimator(config.tracker.body_size)

    # --- the model ----------------------------------------------------------------------------
    @property
    def model(self) -> BodyModel:
        return self._model

    @model.setter
    def model(self, model: BodyModel) -> None:
        """Replace the model between frames: kept limbs keep their orientation, every limb is
        re-seated on its parent (new limbs in their rest placement)."""
        old = self._model
        if self.rotation is not None:
            rot = np.empty((len(model.names), 3, 3))
            trans = np.empty((len(model.names), 3))
            for i, name in enumerate(model.names):
                p = model.parent_index[i]
                if name in old.index:
                    rot[i] = self.rotation[old.index[name]]
                else:
                    rot[i] = rot[p] @ model.placement_rotation[i]
                if p < 0:
                    trans[i] = (self.translation[old.index[name]] if name in old.index
                                else np.zeros(3))
                else:
                    trans[i] = rot[p] @ model.placement_translation[i] + trans[p]
            self.rotation, self.translation = rot, trans
        bad = {n: self._bad_frames[i] for i, n in enumerate(old.names)}
        self._bad_frames = np.array([bad.get(n, 0) for n in model.names], dtype=int)
        free = {n: self._free_frames[i] for i, n in enumerate(old.names)}
        self._free_frames = np.array([free.get(n, 0) for n in model.names], dtype=int)
        self._model = model
        self._bands = Bands.of(model)
        self._previous = None

    def reset(self) -> None:
        """Forget the poses: the next frame initialises again."""
        self.rotation = self.translation = None
        self._forget_history()

    def start(self, start: Start) -> None:
        """Continue from a placed model (its scale and limb poses), with no motion known."""
        if start.model is not self._model:
            self.model = start.model
        self.rotation, self.translation = start.rotation.copy(), start.translation.copy()
        self._forget_history()

    def _forget_history(self) -> None:
        """Forget what the frames before told: the last motion, the walking path, the limbs'
        and the body's bad-frame counts, the recovery's waits."""
        self._previous = None
        self._path.clear()
        self._walking = False
        self._walk_velocity = None
        self._bad_frames[:] = 0
        self._free_frames[:] = 0
        self._bad_body_frames = 0
        self._chain_wait.clear()
        self._chain_failures.clear()
        self._facing_wait = 0
        self._face_confirmed = False

    # --- one frame ----------------------------------------------------------------------------
    def step(self, measurements: Measurements) -> Posture:
        """Fit the model to one frame; the Posture of that frame (empty before the start)."""
        if self.rotation is None and not self._try_start(measurements):
            return Posture(stamp=measurements.stamp)
        took_over = False
        if self.config.nearer_person and self.config.initialisation == "auto":
            nearer = self._nearer_person(measurements)
            took_over = nearer is not None
            if took_over:  # the person meeting the robot is the nearest one
                self.start(nearer)
        start_rot, start_trans = self._predicted(measurements.stamp)
        contact = self._floor_contact(measurements, start_rot, start_trans)
        if contact is not None:
            measurements = dataclasses.replace(
                measurements, point_relations=[*measurements.point_relations, contact])
        frame = FrameInput.gather(measurements, self._model)
        result = fit_frame(self._model, self._bands, start_rot, start_trans, frame, self.config)
        self._previous = (self.rotation, self.translation)
        if self.config.out_of_view_rest and self._views:
            result = self._rest_out_of_view(measurements, result)
        if self.config.walk_uncross_legs and self._walking:
            result = self._uncross_legs(measurements, frame, result)
        if self.config.hip_rotation_deg >= 0.0:
            result = self._knees_forward(result)
        self.rotation, self.translation = result.rotation, result.translation
        self.last_seconds = result.seconds
        data_weight = result.data_weight
        if contact is not None:  # the floor holds an unseen leg; it is no data of it
            data_weight = data_weight.copy()
            for name, weight in zip(contact.model_points, contact.weights):
                data_weight[self._model.point_locations[name][0][0]] -= weight
        evidence = self._check(measurements)
        lost = self._update_lost(data_weight, result.residual, evidence)
        score = evidence.score(self.config.init_min_supported)
        self._bad_body_frames = self._bad_body_frames + 1 if score < self.config.loss_min_score else 0
        if self._bad_body_frames >= self.config.loss_frames and self.config.initialisation == "auto":
            self.reset()  # the person is lost: no joints rather than a track of the room
            return Posture(stamp=measurements.stamp, score=score, evidence=evidence)
        posture = self._posture(measurements.stamp, result, lost)
        posture.score, posture.evidence = score, evidence
        posture.took_over = took_over
        if lost.any() and self.config.reseat_lost:
            self._reseat(lost, evidence)
        if self.rotation is not None and self.config.limb_recovery:
            self._recover_limbs(measurements, frame)
        if self.rotation is not None and self.config.facing_trial_frames > 0 and not self._walking:
            self._try_facing(measurements, frame)  # walking, the direction of travel decides
        views = self._views
        resized = self.body_size.observe(
            self._model, self._bands, result,
            (lambda point, step: seen_past(point, step, views, self.config)) if views else None,
            (lambda point: seen_above(point, views, self.config.init_fit_distance))
            if views else None)
        if resized is not None:  # the same limbs resized: their last motion still predicts
            previous, self.model = self._previous, resized
            self._previous = previous
        if self.rotation is not None:
            self._walking = self._turn_to_heading(measurements.stamp)
            # the face's skin is never on the back of the head, but a skin blob labelled the
            # face may be the back of a head or a neck: a person walking says more, and so does
            # a face seen squarely on the model's face before the person turned their back
            lines, weight = measurements.line_relations, self.config.face_facing_min_weight
            if face_confirms_facing(self._model, self.rotation, self.translation, lines, weight):
                self._face_confirmed = True
            elif not self._walking and not self._face_confirmed and faces_away_from_face(
                    self._model, self.rotation, self.translation, lines, weight):
                self._turn_round()
        return posture

    def _no_motion(self, moved: np.ndarray, rot: np.ndarray, trans: np.ndarray) -> None:
        """Limbs ``moved`` (a mask (L,) or indices) that a rule put elsewhere after the fit
        have no motion to predict: their previous poses become their poses ``rot`` (L, 3, 3),
        ``trans`` (L, 3)."""
        if self._previous is None:
            return
        prev_rot, prev_trans = self._previous[0].copy(), self._previous[1].copy()
        prev_rot[moved], prev_trans[moved] = rot[moved], trans[moved]
        self._previous = (prev_rot, prev_trans)

    def _leg_chains(self) -> tuple[list[int], list[int], str, str] | None:
        """The left and right leg (limb indices, parents first) and their ankle points; None
        where the model has no two legs with ankles."""
        model = self._model
        ends = []
        for ankle in ("l_ankle", "r_ankle"):
            if ankle not in model.point_locations:
                return None
            limb = model.point_locations[ankle][0][0]
            chain = [limb]
            while model.parent_index[chain[0]] > 0:
                chain.insert(0, int(model.parent_index[chain[0]]))
            if model.parent_index[chain[0]] != 0:
                return None
            ends.append(chain)
        if ends[0][0] == ends[1][0] or len(ends[0]) != len(ends[1]):
            return None
        return ends[0], ends[1], "l_ankle", "r_ankle"

    def _ankles_crossed(self, rot: np.ndarray, trans: np.ndarray, legs) -> bool:
        """Whether the left ankle lies right of the right ankle across the torso's left axis
        (horizontal): walking feet never cross the midline (a step's width is positive)."""
        left = rot[0][:, 1].copy()
        left[2] = 0.0
        norm = float(np.linalg.norm(left))
        if norm < 1e-9:
            return False
        ankles = [rot[limb] @ local + trans[limb]
                  for limb, local in (self._model.point_locations[n][0] for n in legs[2:])]
        return float((ankles[0] - ankles[1]) @ left) < 0.0

    def _uncross_legs(self, measurements: Measurements, frame: FrameInput, result):
        """The fit with each leg re-aimed at the other's foot, where its feet cross (the left
        ankle right of the right one across the hips) while the torso walks: each leg takes
        the other's posture turned about its own hip onto the other's ankle, the trial is
        refined by ``init_refine_iterations`` loop iterations, and kept where its feet no
        longer cross and it leaves no more of the person's points unexplained (truncated
        cost) than the fit refined as long, give or take what a chain's re-seat must gain
        (``limb_recovery_min_gain``): both cover about the same space. When the legs pass each
        other, the model's leading leg (its prediction running on) meets the other leg's data
        first and takes them: each leg then lies on the other's data, a posture no walker takes, which every
        per-limb measure passes and the joint bands hold (a hip turned 10 degrees inward)."""
        legs = self._leg_chains()
        rot, trans = result.rotation, result.translation
        if legs is None or not self._ankles_crossed(rot, trans, legs):
            return result
        model, t = self._model, self.config
        trial_rot, trial_trans = rot.copy(), trans.copy()
        for leg, other, ankle in ((legs[0], legs[1], legs[3]), (legs[1], legs[0], legs[2])):
            hip, other_hip = trans[leg[0]], trans[other[0]]
            limb, local = model.point_locations[ankle][0]
            target = rot[limb] @ local + trans[limb]
            aim = _rotation_between(target - other_hip, target - hip)
            for mine, theirs in zip(leg, other):
                trial_rot[mine] = aim @ rot[theirs]
                trial_trans[mine] = aim @ (trans[theirs] - other_hip) + hip
        points, weights = person_points(measurements, model, rot, trans, t)
        if float(np.sum(weights)) <= 0.0:
            return result
        refine, cost_of, current = trial_baseline(model, self._bands, rot, trans, frame, points,
                                                  weights, t)
        trial = fit_frame(model, self._bands, trial_rot, trial_trans, frame, refine)
        # both cover about the same space: where the data hardly tell them apart (by less
        # than a chain's re-seat must gain), the posture a walker takes wins
        slack = needed_gain(t.limb_recovery_min_gain, float(np.sum(weights)), t)
        if (self._ankles_crossed(trial.rotation, trial.translation, legs)
                or cost_of(trial.rotation, trial.translation) > current + slack):
            return result
        moved = np.zeros(len(model.names), dtype=bool)
        moved[legs[0] + legs[1]] = True
        self._bad_frames[moved] = 0
        self._free_frames[moved] = 0
        self._no_motion(moved, trial.rotation, trial.translation)  # legs re-aimed
        return dataclasses.replace(trial, seconds=result.seconds)

    def _turn_to_heading(self, stamp: float) -> bool:
        """Turn the model toward the walking direction for the next frame (module docstring);
        whether the torso walks (the walking direction then says which way the model faces)."""
        t = self.config
        self._walk_velocity = None
        self._path.append((float(stamp), *self.translation[0, :2]))
        while len(self._path) > 2 and abs(stamp - self._path[1][0]) >= t.heading_window_s:
            self._path.popleft()  # keep the newest span reaching at least the window
        span = stamp - self._path[0][0]
        if abs(span) < t.heading_window_s:
            return False
        # walking over the window (its mean velocity) and now, the same way (where the order
        # is not 1): the mean alone says a person who stopped a quarter second ago still walks,
        # and the velocity now of a parabola through a stop may point back the way they came
        path = np.array(self._path)
        mean, velocity = path_velocity(path, 1), path_velocity(path, t.heading_path_order)
        if (min(float(np.linalg.norm(mean)), float(np.linalg.norm(velocity))) < t.heading_min_speed
                or float(mean @ velocity) <= 0.0):
            return False
        # the fit starts on along the mean: a frame ahead, the velocity now overshoots where a
        # walker stops or slows within a stride (a parabola over the window is smoother than
        # either), and a model left in front of the person has no data within reach
        self._walk_velocity = mean
        forward = self.rotation[0][:2, 0]
        off = float(np.arctan2(forward[0] * velocity[1] - forward[1] * velocity[0],
                               forward @ velocity))
        excess = abs(off) - np.radians(t.heading_tolerance_deg)
        if excess > 0.0:
            if abs(off) > np.radians(_AGAINST_MOTION_DEG):
                self._turn_round()
            elif t.heading_gain > 0.0:
                self._turn_about_torso(float(np.sign(off)) * t.heading_gain * excess)
        # people walk forward: the walk says which way the model faces, as a face seen squarely
        # does, and a skin blob on the back of the head of a walker who stops turns nothing round
        self._face_confirmed = True
        return True

    def _turn_about_torso(self, angle: float) -> None:
        """Turn every limb (and the last frame's poses, so the prediction turns along) by
        ``angle`` rad about the vertical through the torso's origin."""
        turn = rotation_z(angle)
        pivot = self.translation[0].copy()

        def turned(rot, trans):
            return turn @ rot, (trans - pivot) @ turn.T + pivot

        self.rotation, self.translation = turned(self.rotation, self.translation)
        if self._previous is not None:
            self._previous = turned(*self._previous)

    def _turn_round(self) -> None:
        """Swap the model's front and back where it stands: each limb takes its left-right
        partner's place turned half round about its own axis (the torso about its own). The
        cylinders are symmetric, so the model covers the same space, however it leans; only
        which limb is left and which is right changes. The facing is a new guess: a face must
        confirm it again."""
        self._face_confirmed = False
        self.rotation, self.translation = turned_round(self._model, self.rotation, self.translation)
        if self._previous is not None:
            self._previous = turned_round(self._model, *self._previous)
        self._bad_frames = self._bad_frames[partners(self._model)]

    def _floor_contact(self, measurements: Measurements, rot: np.ndarray,
                       trans: np.ndarray) -> PointRelations | None:
        """Relations holding each ankle whose limb data did not hold in the last frame where
        a standing person's is: on the floor (at the model's standing ankle height) below its
        hip (None: all held, ``floor_contact_weight`` 0, or no 3D points in the frame). The data cannot say where an
        unseen leg is; the floor and the rest posture the start assumes can."""
        weight = self.config.floor_contact_weight
        if weight <= 0.0 or not (measurements.free or measurements.body):
            return None  # without 3D points (2D input alone) no limb is seen in depth
        model = self._model
        names, points = [], []
        normal, offset = (measurements.floor if measurements.floor is not None
                          else (np.array([0.0, 0.0, 1.0]), 0.0))
        for name in _HIP_OF:
            if name not in model.point_locations or _HIP_OF[name] not in model.point_locations:
                continue
            limb, local = model.point_locations[name][0]
            if self._bad_frames[limb] == 0:
                continue
            standing = self._standing_poses()
            height = float((standing[0][limb] @ local + standing[1][limb])[2])
            hip_limb, hip_local = model.point_locations[_HIP_OF[name]][0]
            hip = rot[hip_limb] @ hip_local + trans[hip_limb]
            names.append(name)
            points.append(hip - (float(hip @ normal) - offset - height) * normal)
        if not names:
            return None
        return PointRelations.make(names, np.array(points), weight, source="floor")

    def _standing_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """The model's standing rest posture at the origin (``BodyModel.standing_poses``),
        kept while the model stays the same (models are never changed in place; the body-size
        estimate makes new ones)."""
        if self._standing is None or self._standing[0] is not self._model:
            self._standing = (self._model, self._model.standing_poses((0.0, 0.0), 0.0))
        return self._standing[1]

    def _predicted(self, stamp: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The start poses of the next fit: the last poses moved on by ``prediction`` times
        each limb's motion between the last two frames (its origin's shift, its rotation).
        Where the torso walks (``walk_prediction``), the torso moves on instead by its
        velocity over the walking window (``_walk_velocity``) times the time to ``stamp``,
        the other limbs hanging from it: a walk is steady over half a second, and half of one frame's motion left
        a person walking at 1 m/s 0.2-0.3 m behind for about ten frames (a model left in
        front of a person walking away is in the free space the sensor sees through, and the
        whole-body check lost them).

        Only limbs that data held in the last frame are moved on: the drift of a limb that only
        its bands and the prior moved is no motion to extrapolate. With ``carry_unheld``, such a
        limb starts instead where its parent's start pose carries it at its last joint angle
        (an arm hidden while the body turns turns with the body).
        """
        if self._previous is None or self.config.prediction == 0.0:
            return self._walked_on(self.rotation, self.translation, stamp)
        prev_rot, prev_trans = self._previous
        factor = np.where(self._bad_frames == 0, self.config.prediction, 0.0)
        turn = self.rotation @ np.transpose(prev_rot, (0, 2, 1))
        step = rotations_from_vectors(factor[:, None] * rotation_vectors(turn))
        rot = step @ self.rotation
        trans = self.translation + factor[:, None] * (self.translation - prev_trans)
        if self.config.carry_unheld:
            parent = self._model.parent_index
            for i in np.nonzero((self._bad_frames > 0) & (parent >= 0))[0]:  # parents first
                p = parent[i]
                rel_rot = self.rotation[p].T @ self.rotation[i]
                rel_trans = self.rotation[p].T @ (self.translation[i] - self.translation[p])
                rot[i] = rot[p] @ rel_rot
                trans[i] = rot[p] @ rel_trans + trans[p]
        return self._walked_on(rot, trans, stamp)

    def _walked_on(self, rot: np.ndarray, trans: np.ndarray, stamp: float | None
                   ) -> tuple[np.ndarray, np.ndarray]:
        """The predicted poses with the torso's horizontal shift from the last poses replaced
        by the walking velocity times the time to ``stamp`` (the other limbs hung from it at
        their joints), where the torso walks and ``walk_prediction`` is on; else (or without a
        stamp) as they are."""
        velocity = self._walk_velocity
        if velocity is None or stamp is None or not self.config.walk_prediction or not self._path:
            return rot, trans
        dt = float(stamp) - self._path[-1][0]  # negative for a tracker stepping backwards
        trans = trans.copy()
        trans[0, :2] = self.translation[0, :2] + velocity * dt
        # every other limb hangs from its parent where it hangs now, turned as predicted: a
        # foot planted while the body walks on is not carried along at the walking speed
        parent = self._model.parent_index
        for i in range(1, len(trans)):  # parents first
            p = parent[i]
            hang = self.rotation[p].T @ (self.translation[i] - self.translation[p])
            trans[i] = rot[p] @ hang + trans[p]
        return rot, trans

    def _try_start(self, measurements: Measurements) -> bool:
        if self.config.initialisation == "config":
            self.start(start_from_config(self.config, self._model))
            return True
        if self._search_wait > 0:  # the search is costly; the backward pass fills the gap
            self._search_wait -= 1
            return False
        if measurements.free or measurements.body:
            start = find_start(measurements, self.config, self._model)
            self._search_wait = self.config.init_retry_frames - 1 if start is None else 0
        else:  # 2D input only: the face ray is all there is
            start = start_from_face_ray(measurements.line_relations, self.config, self._model)
        if start is None:
            return False
        self.start(start)
        return True

    def _nearer_person(self, measurements: Measurements) -> Start | None:
        """A start on a person nearer the sensor than the one tracked, found among the body
        points (what moved) outside the model's whole-body box and nearer than its torso (at
        least ``init_min_points`` of them): a start made before the person walked in, on
        another passing behind, is given up for them as the start would have chosen. A search
        in vain doubles the wait before the next (``init_retry_frames`` to 8 times it)."""
        t = self.config
        if self._nearer_wait > 0:
            self._nearer_wait -= 1
            return None
        body = [m for m in measurements.body if len(m.points)]
        if t.init_tof_only and any(m.source == "tof" for m in body):
            body = [m for m in body if m.source == "tof"]  # as the start searches
        origin = next((measurements.viewpoints[m.source] for m in body
                       if m.source in measurements.viewpoints), None)
        if not body or origin is None:
            return None
        points = np.concatenate([m.points for m in body])
        weights = np.concatenate([m.weights for m in body])
        corners = self._model.box_corners_world(self.rotation, self.translation, t.body_box_margin)
        lo, hi = corners.reshape(-1, 3).min(axis=0), corners.reshape(-1, 3).max(axis=0)
        outside = ~within_box(points, lo, hi)
        reach = np.linalg.norm(points[:, :2] - origin[:2], axis=1)
        nearer = outside & (reach < float(np.linalg.norm(self.translation[0, :2] - origin[:2])))
        if nearer.sum() < t.init_min_points:
            return None
        start = start_among(measurements, points[nearer], weights[nearer], t, self._model)
        if start is None:
            self._nearer_wait = t.init_retry_frames * 2 ** min(self._nearer_failures, 3)
            self._nearer_failures += 1
            return None
        self._nearer_failures = 0
        return start

    def _check(self, measurements: Measurements) -> Evidence:
        """The whole-body evidence for the current poses (thinned clouds: a cheap check)."""
        cap = self.config.loss_check_points
        errors = ErrorModel.of(self.config)
        person = weights = None
        if measurements.body:
            person = thinned(np.concatenate([m.points for m in measurements.body]), cap)
            weights = thinned(np.concatenate([m.weights for m in measurements.body]), cap)
            # only the body points where the model is (its whole-body box, step 1's): a second
            # person elsewhere in the room is no evidence against the model on the first
            corners = self._model.box_corners_world(self.rotation, self.translation,
                                                    self.config.body_box_margin)
            lo, hi = corners.reshape(-1, 3).min(axis=0), corners.reshape(-1, 3).max(axis=0)
            inside = within_box(person, lo, hi)
            person, weights = person[inside], weights[inside]
        nearby = nearby_weights = None
        if measurements.free:
            nearby = np.concatenate([thinned(m.points, cap) for m in measurements.free])
            nearby_weights = np.concatenate([thinned(m.weights, cap) for m in measurements.free])
        self._views = range_images(measurements, self.config.view_bin, cap, errors)
        return gather_evidence(self._model, self.rotation, self.translation, person,
                               self._views, self.config.kdtree_spacing, errors, nearby, weights,
                               nearby_weights)

    def _update_lost(self, data_weight: np.ndarray, residual: np.ndarray, evidence: Evidence) -> np.ndarray:
        bad = (data_weight < self.config.lost_min_weight) | (residual > self.config.lost_residual)
        self._bad_frames = np.where(bad, self._bad_frames + 1, 0)
        # a limb the sensors see through is no longer on the person, however many points hold
        # it (an arm left raised sideways keeps the torso's shoulder points)
        free = evidence.in_free_space(self.config.limb_free_share, self.config.limb_free_min_samples)
        if len(free) != len(bad):
            free = np.zeros(len(bad), dtype=bool)
        self._free_frames = np.where(free & (self._model.parent_index >= 0), self._free_frames + 1, 0)
        return (self._bad_frames >= self.config.lost_frames) | (self._free_frames >= self.config.lost_frames)

    def _reseat(self, lost: np.ndarray, evidence: Evidence) -> None:
        """Put each lost subtree back on its parent in the rest posture, unless the sensor
        sees through where the rest posture would put it (more of its surface there in free
        space than on data: arms raised above the view are not down, where the wall shows)
        while it is out of sight where it is (``evidence``: the frame's, at the current poses)."""
        model = self._model
        subtree_lost = lost.copy()
        for i in range(len(lost) - 1, 0, -1):  # children come after their parents
            subtree_lost[model.parent_index[i]] &= subtree_lost[i]
        if subtree_lost[0] and self.config.initialisation == "auto":
            self.reset()
            return
        rot, trans = model.rested(self.rotation, self.translation, subtree_lost)
        roots = [i for i in np.nonzero(subtree_lost)[0] if model.parent_index[i] >= 0
                 and not subtree_lost[model.parent_index[i]]]
        if roots and self._views:
            errors = ErrorModel.of(self.config)
            seen, through = limb_free_space(model, rot, trans, self._views,
                                            self.config.kdtree_spacing, errors)
            through_now = evidence.limb_contradicted
            for root in roots:
                subtree = self._model.subtree(root)
                if (through[subtree].sum() > seen[subtree].sum()
                        and through[subtree].sum() > through_now[subtree].sum()):
                    subtree_lost[subtree] = False
                    rot[subtree], trans[subtree] = self.rotation[subtree], self.translation[subtree]
        self.rotation, self.translation = rot, trans
        self._free_frames[subtree_lost] = 0  # re-seated: judged afresh where it is now
        if self._previous is not None:  # a re-seated limb has no motion to predict
            for i in np.nonzero(subtree_lost)[0]:
                self._previous[0][i], self._previous[1][i] = rot[i], trans[i]

    def _recover_limbs(self, measurements: Measurements, frame: FrameInput) -> None:
        """Re-seat each limb chain that explains less of the person than lies unexplained
        within its reach, where a trial posture explains more (``recovery``)."""
        t = self.config
        model = self._model
        points, weights = person_points(measurements, model, self.rotation, self.translation, t)
        total = float(np.sum(weights))
        if total <= 0.0:
            return
        tau = t.init_fit_distance
        distances = None
        standing = {model.point_locations[n][0][0] for n in _HIP_OF if n in model.point_locations}
        for chain in chains(model):
            root = int(np.nonzero(chain)[0][0])
            if self._chain_wait.get(root, 0) > 0:
                self._chain_wait[root] -= 1
                continue
            if distances is None:
                distances = surface_distances(model, self.rotation, self.translation, points)
            check = check_chain(model, self.rotation, self.translation, distances, points,
                                weights, chain, tau)
            needed = needed_gain(t.limb_recovery_min_gain, total, t)
            free = bool((self._free_frames[chain] > 0).any()) and check.explains < needed
            lost = None
            if t.limb_recovery_lost and not (t.floor_contact_weight > 0.0 and
                                             any(chain[i] for i in standing)):
                # a lost leg has a prior of its own, the floor contact: what it finds out of
                # it (the chair under a person sitting down, the other leg) is no leg's data
                lost = chain & (self._bad_frames >= t.lost_frames)
            if (not free and (lost is None or not lost.any())
                    and (check.unexplained < needed or check.unexplained <= check.explains)):
                continue
            found = recover_chain(model, self._bands, self.rotation, self.translation, chain,
                                  check, frame, points, weights, self._views, t, free, lost)
            if found is None:
                # each trial in vain doubles the wait (to 8 times): data a chain cannot explain
                # (a table beside the person, another person) do not cost a search every frame
                failed = self._chain_failures.get(root, 0)
                self._chain_failures[root] = failed + 1
                self._chain_wait[root] = t.limb_recovery_retry_frames * 2 ** min(failed, 3)
                continue
            self._chain_failures[root] = 0
            self.rotation, self.translation = found.rotation, found.translation
            self._bad_frames[chain] = 0
            self._free_frames[chain] = 0
            self._no_motion(chain, found.rotation, found.translation)  # a re-seated chain
            distances = None  # the model moved: measure again for the next chain

    def _rest_out_of_view(self, measurements: Measurements, result):
        """The fit with each part hanging from the torso (head, arm; a leg where the floor
        contact does not hold it: ``floor_contact_weight`` 0, or the leg lies in view, folded up
        onto the torso's data as no standing leg is) put at rest on the torso where
        that rest posture lies (the most of its sensor-facing surface) above or below every
        sensor's view and the part explains almost nothing the rest of the model does not (less
        than ``limb_recovery_min_gain`` of the person's points): a head above the view otherwise
        slides down onto the shoulders' data, which the torso explains anyway. Where nothing is
        seen, the prior (the part at rest on the torso, within its joints' ranges) is the best
        guess. The views are the last frame's: the field of view does not move between frames."""
        t, model = self.config, self._model
        rot, trans = result.rotation, result.translation
        rest_rot, rest_trans = model.rested(rot, trans, np.ones(len(model.names), dtype=bool))
        in_view, beyond, facing = limb_in_view(model, rest_rot, rest_trans, self._views,
                                               t.kdtree_spacing)
        data = _PersonData(measurements, model, rot, trans, t)  # only a part out of view asks
        changed = False
        new_rot, new_trans = rot.copy(), trans.copy()
        # an unseen leg has a prior of its own: the floor under a standing person's ankle
        standing = {model.point_locations[n][0][0] for n in _HIP_OF if n in model.point_locations}
        seen_now = None  # where each limb is seen at the fitted poses (only for the legs)
        for root in np.nonzero(model.parent_index == 0)[0]:
            part = self._model.subtree(root)
            if beyond[part].sum() < 0.5 * facing[part].sum():
                continue  # at rest it would be seen, or lies beside the view (walking in)
            if t.floor_contact_weight > 0.0 and any(part[i] for i in standing):
                # an unseen leg has a prior of its own, the floor contact, which holds it
                # out of view; a leg folded up into the view is no longer held by it
                if seen_now is None:
                    seen_now = limb_in_view(model, rot, trans, self._views, t.kdtree_spacing)
                inside, _, facing_now = seen_now
                if inside[part].sum() < 0.5 * facing_now[part].sum() or facing_now[part].sum() == 0:
                    continue
            check = check_chain(model, rot, trans, data.distances, data.points, data.weights,
                                part, t.init_fit_distance)
            if data.total > 0.0 and check.explains >= t.limb_recovery_min_gain * data.total:
                continue  # it explains data of its own where it is
            new_rot[part], new_trans[part] = rest_rot[part], rest_trans[part]
            changed = True
        changed |= self._rest_out_of_view_on_parent(new_rot, new_trans, data, standing,
                                                    changed_parts=~np.all(
                                                        (new_rot == rot), axis=(1, 2)))
        if not changed:
            return result
        moved = np.any(new_trans != trans, axis=1) | np.any(new_rot != rot, axis=(1, 2))
        self._no_motion(moved, new_rot, new_trans)  # parts put at rest
        return dataclasses.replace(result, rotation=new_rot, translation=new_trans)

    def _rest_out_of_view_on_parent(self, rot: np.ndarray, trans: np.ndarray,
                                    data: "_PersonData", standing: set[int],
                                    changed_parts: np.ndarray) -> bool:
        """The rule of ``_rest_out_of_view`` one joint further out, on ``rot``, ``trans`` in
        place: a lower arm (a lower leg where the floor contact is off) whose rest on
        its parent as fitted (the elbow straight) lies above or below every view, and that
        explains almost nothing its own chain and the torso do not, while nothing the model
        leaves unexplained lies within its reach, is put at rest on its parent.
        An upper arm on its data with the hand below the view otherwise folds its forearm up
        onto the torso's or the other arm's data, which they explain anyway. True where a
        limb moved.

        The view test comes first: it is the cheaper, and in most frames no part at rest lies
        out of view, so the person's points are not gathered. Each part rests on its own
        parent, which stays where it is, and a limb's counts in view are its own samples', so
        resting all of the parts at once gives each the counts it has resting alone."""
        t, model = self.config, self._model
        parts = []
        for root in np.nonzero(model.parent_index > 0)[0]:
            if model.parent_index[model.parent_index[root]] != 0 or changed_parts[root]:
                continue  # only the second joint out from the torso, not a part put at rest
            part = self._model.subtree(root)
            if t.floor_contact_weight > 0.0 and any(part[i] for i in standing):
                continue  # a lower leg has a prior of its own: the floor contact
            parts.append((root, part))
        if not parts:
            return False
        rest_rot, rest_trans = model.rested(rot, trans, np.any([p for _, p in parts], axis=0))
        _, beyond, facing = limb_in_view(model, rest_rot, rest_trans, self._views,
                                         t.kdtree_spacing)
        chosen = []
        for root, part in parts:
            if beyond[part].sum() < 0.5 * facing[part].sum() or facing[part].sum() == 0:
                continue  # at rest it would be seen, or lies beside the view
            # what it explains beside its own chain and the torso: two forearms together
            # (a clap) each explain the other's data, and neither is folded away
            core = self._model.subtree(int(model.parent_index[root]))
            core[0] = True
            check = check_chain(model, rot, trans, np.where(core[:, None], data.distances, np.inf),
                                data.points, data.weights, part, t.init_fit_distance)
            if data.total > 0.0 and check.explains >= t.limb_recovery_min_gain * data.total:
                continue  # it explains data of its own where it is
            within = check_chain(model, rot, trans, data.distances, data.points, data.weights,
                                 part, t.init_fit_distance)
            if within.unexplained >= t.limb_recovery_min_gain * data.total:
                continue  # data no limb explains lie within its reach: it may be seen there
            chosen.append(part)
        for part in chosen:  # every part judged at the poses as fitted
            rot[part], trans[part] = rest_rot[part], rest_trans[part]
        return bool(chosen)

    def _knees_forward(self, result):
        """The fit with each leg whose lower leg its data did not hold in the last frame (as
        for the floor contact) turned about the line from its hip to its ankle until its knee
        points within ``hip_rotation_deg`` of the torso's forward direction (about that line).
        The knee is a hinge that bends one way and the hip turns the thigh about its own axis
        by at most about 45 degrees either way (AAOS), so a knee behind or beside the line
        from hip to ankle is a posture no person takes; the bands and the hinge's range do not
        say it (the hip's cone limits where the thigh points, not its turn about itself), and an
        unseen leg held only by the floor contact at its ankle bent its knee backwards through a
        squat. Turning about the hip-ankle line keeps both ends where the torso and the data
        (or the floor contact) put them. A leg on its data is left to them: the torso's facing
        lags a walker's turn, and walking legs turned to it were pulled off their data (default
        set walk_s00 and wide2 020 walk, tof: class 1 to 0)."""
        model = self._model
        rot, trans = result.rotation, result.translation
        forward = rot[0][:, 0]
        limit = np.radians(self.config.hip_rotation_deg)
        new_rot, new_trans = rot, trans
        for ankle in ("l_ankle", "r_ankle"):
            if ankle not in model.point_locations:
                continue
            shin, ankle_local = model.point_locations[ankle][0]
            thigh = int(model.parent_index[shin])
            if thigh <= 0 or self._bad_frames[shin] == 0:
                continue  # a lower leg its data held in the last frame: they place it
            hip = trans[thigh]
            line = rot[shin] @ ankle_local + trans[shin] - hip
            length = float(np.linalg.norm(line))
            if length < 1e-9:
                continue
            u = line / length
            # where the knee points: the thigh's forward axis (the hinge bends the shin back
            # from it), across the line; for a straight leg that is the thigh's turn about
            # itself, which the knee's own offset, a millimetre of noise, would not tell
            bend = rot[thigh][:, 0] - (rot[thigh][:, 0] @ u) * u
            ahead = forward - (forward @ u) * u
            if np.linalg.norm(bend) < 1e-9 or np.linalg.norm(ahead) < 1e-9:
                continue  # the thigh's forward along the line, or the torso's
            angle = float(np.arctan2(u @ np.cross(ahead, bend), ahead @ bend))
            if abs(angle) <= limit:
                continue
            turn = rotation_from_vector(-(angle - np.sign(angle) * limit) * u)
            leg = self._model.subtree(thigh)
            if new_rot is rot:
                new_rot, new_trans = rot.copy(), trans.copy()
            new_rot[leg] = turn @ rot[leg]
            new_trans[leg] = (trans[leg] - hip) @ turn.T + hip
        if new_rot is rot:
            return result
        self._no_motion(np.any(new_trans != trans, axis=1), new_rot, new_trans)  # legs turned
        return dataclasses.replace(result, rotation=new_rot, translation=new_trans)

    def _try_facing(self, measurements: Measurements, frame: FrameInput) -> None:
        """Every ``facing_trial_frames`` frames, turn the model round where the turned-round
        model explains the person better and does not put the face's skin on the back of the
        head (``recovery.try_turned_round``)."""
        if self._facing_wait > 0:
            self._facing_wait -= 1
            return
        self._facing_wait = self.config.facing_trial_frames - 1
        points, weights = person_points(measurements, self._model, self.rotation,
                                        self.translation, self.config)
        found = try_turned_round(self._model, self._bands, self.rotation, self.translation,
                                 frame, points, weights, self.config)
        if found is None or faces_away_from_face(self._model, found[0], found[1],
                                                 measurements.line_relations,
                                                 self.config.face_facing_min_weight):
            return
        self._turn_round()  # left and right swapped, the last motion turned along
        self.rotation, self.translation = found[0], found[1]

    def _posture(self, stamp: float, result, lost: np.ndarray) -> Posture:
        model, rot, trans = self._model, result.rotation, result.translation
        # a point on one limb is that limb's (the mean of one, x / 1, is x to the bit)
        points = {
            name: (rot[where[0][0]] @ where[0][1] + trans[where[0][0]] if len(where) == 1
                   else np.mean([rot[i] @ p + trans[i] for i, p in where], axis=0))
            for name, where in model.point_locations.items()
        }
        c = result.correspondences
        return Posture(
            stamp=stamp,
            limb_poses={n: Transform(rot[i].copy(), trans[i].copy())
                        for i, n in enumerate(model.names)},
            joints={n: points[n] for n in JOINT_NAMES if n in points},
            points=points,
            fits={n: LimbFit(int(result.n_points[i]), float(result.residual[i]), bool(lost[i]))
                  for i, n in enumerate(model.names)},
            iterations=result.iterations,
            converged=result.converged,
            correspondences=PostureCorrespondences(c.data, c.model, c.limb, _KIND_NAMES[c.kind]),
        )


class _PersonData:
    """The person's points near the model at poses ``rot``, ``trans`` (``person_points``),
    their total weight and the limbs' surface distances (``surface_distances``), each
    computed when first asked: a rule that needs none of them costs nothing."""

    def __init__(self, measurements: Measurements, model: BodyModel, rot: np.ndarray,
                 trans: np.ndarray, config):
        self._args = (measurements, model, rot, trans, config)

    @cached_property
    def _gathered(self) -> tuple[np.ndarray, np.ndarray]:
        return person_points(*self._args)

    @property
    def points(self) -> np.ndarray:
        return self._gathered[0]

    @property
    def weights(self) -> np.ndarray:
        return self._gathered[1]

    @cached_property
    def total(self) -> float:
        return float(np.sum(self.weights))

    @cached_property
    def distances(self) -> np.ndarray:
        _, model, rot, trans, _ = self._args
        return surface_distances(model, rot, trans, self.points)


def _rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, 3) the smallest rotation taking the direction of ``a`` (3,) onto that of ``b``."""
    a = a / max(float(np.linalg.norm(a)), 1e-12)
    b = b / max(float(np.linalg.norm(b)), 1e-12)
    axis = np.cross(a, b)
    sin, cos = float(np.linalg.norm(axis)), float(a @ b)
    if sin < 1e-12:
        return np.eye(3)  # parallel (antiparallel does not arise: both point down a leg)
    return rotation_from_vector(axis / sin * np.arctan2(sin, cos))


def path_velocity(path: np.ndarray, order: int = 2) -> np.ndarray:
    """(2,) the horizontal velocity, m/s, at the newest of the torso's path (P, 3) (stamp s,
    x, y m, oldest first; the stamps may run backwards, for a tracker stepping back through the
    batch: the velocity is then still along real time). ``order`` 1: the mean velocity over the
    path (its ends' difference), which is the velocity half the path's span ago: on a person
    walking a curve it lags their heading by half the span times the turn rate (45 degrees
    over half a second, at the 90 degrees a second of a walker turning round a corner).
    ``order`` 2: the derivative at the newest stamp of the least-squares constant-acceleration
    path (a parabola in time per axis) through every sample: no lag on a steady curve, nor
    at a start or a stop, for a few times the noise of the mean (falling back to the ends'
    difference on fewer than four samples)."""
    stamps, xy = path[:, 0], path[:, 1:3]
    if order < 2 or len(path) < 4:
        return (xy[-1] - xy[0]) / (stamps[-1] - stamps[0])
    tau = stamps - stamps[-1]
    design = np.stack([np.ones_like(tau), tau, tau * tau], axis=1)
    coefficients, *_ = np.linalg.lstsq(design, xy, rcond=None)
    return coefficients[1]
