"""ARNE's control system (figure 6.2): map-maker, simulated hippocampus and behaviour.

Every time step: a sonar scan; Lee and Recce's localisation and map-maker fold it into
the map (4.5); provisional elements the scan contradicts are deleted (6.2.1); the
confirmed map is converted to robot-centred coordinates and rotated by the head-direction
angle (6.1.3); every trained unit scores it (6.2.1; over a neighbourhood of poses, and no
unit fires while the map holds fewer than 2 lines: docs/decisions.md); in exploration mode
it is then stored in a naive place unit;
the running averages and the mode transitions of 6.3 follow (exploration and recall still
track every angle's firing by the units of earlier visits: a known room found at another
angle starts recall there, recall moves to an angle where more units fire, dropping what it
recalled, and a recalled goal disproved on arrival discredits the angle that recalled it);
recall merges
the maps of the firing units as provisional elements; then the robot moves: wall following in
orientation and exploration mode, and in recall mode straight along the shortest path
through free space to a provisional goal, or wall following when there is none.

:class:`ControlSystem` is the pure decision-maker (scans in, commands out);
:func:`run_session` drives a :class:`~thesis_lib.robot.arne.SimulatedArne` with it in
closed loop and can write the run as a trace with ``goal`` records.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from thesis_lib import geometry, trace
from thesis_lib.hippocampus.frames import (
    CameraParams,
    camera_sees,
    egocentric_map,
    from_egocentric,
    room_map,
)
from thesis_lib.hippocampus.modes import (
    EXPLORATION,
    ORIENTATION,
    RECALL,
    ModeParams,
    RunningAverage,
    next_mode,
)
from thesis_lib.hippocampus.place import Hippocampus
from thesis_lib.hippocampus.recall import Overlay, RecallParams
from thesis_lib.mapping import ekf
from thesis_lib.mapping.grid import DANGEROUS, FREE, Grid
from thesis_lib.mapping.leerecce import LeeRecceMapper, LeeRecceParams, extract_rcds
from thesis_lib.mapping.planning import plan_path
from thesis_lib.robot.explore import Command, WallFollower, WallFollowParams, dead_reckon

#: Chapter 6's neocortex: Lee and Recce's map-maker with the consistency options (rough-wall
#: readings ascribed to lines by equation 8.1, point chains turned into lines, fragments and
#: doubles merged, lines that readings see through deleted; docs/decisions.md, chapter 6).
#: Chapters 7 and 9 use the plain one.
NEOCORTEX = LeeRecceParams(rough_lines=True, point_chains=True, merge_fragments=True,
                            cut_lines=True)
#: Its localisation: Lee and Recce's EKF on that map, corrected by line features only, with
#: a 0.15 m association window (issue 17; docs/decisions.md, 4.5.5).
NEOCORTEX_EKF = ekf.EkfParams(mapper=NEOCORTEX, use_points=False, search_window=0.15)


@dataclass(frozen=True)
class ControlParams:
    """Everything ARNE's control system needs beyond the hippocampus's own constants."""

    modes: ModeParams = field(default_factory=ModeParams)  # 6.3
    recall: RecallParams = field(default_factory=RecallParams)  # 6.2.1
    # Lee and Recce's wall following, as in every chapter's runs
    follow: WallFollowParams = field(default_factory=WallFollowParams)
    ekf: ekf.EkfParams = field(default_factory=lambda: NEOCORTEX_EKF)  # 4.5.5, issue 17
    camera: CameraParams = field(default_factory=CameraParams)  # 6.1.2
    localise: bool = True  # run Lee and Recce's incremental localisation (4.5.5)
    step: float = 0.30  # m, one goal-directed move (Lee and Recce's 30 cm step)
    safety: float = 0.10  # m kept clear in front of a goal-directed move: our choice
    min_step: float = 0.05  # m, shorter moves are not made: our choice
    # the lines passed to the hippocampus (and counted for the modes' "2 lines", 6.3): only
    # established ones, as point features are not passed (6.2.1): our choice
    min_line_points: int = 6  # reflection points ascribed to the line
    min_line_length: float = 0.5  # m
    corner_overhang: float = 0.7  # m: a line's end this far past a corner is cut there
    # exploration mode stores this step's map before the units are scored (True: a unit
    # then fires at the position that trained it, and is counted in that step's recall
    # quality). False (the thesis's order, the default again since issue 17's third pass,
    # when units scored over a neighbourhood of poses re-fire a step on): score first,
    # a unit first scored one step (30 cm) later; docs/decisions.md, chapter 6.
    store_before_scoring: bool = False
    # exploration mode keeps the head-direction search's running averages (the stored maps'
    # angle stays fixed); when the best angle's average exceeds the exploration -> recall
    # threshold, or another angle's reaches recall mode's revision rule (at least 1.0 and
    # ``revise_margin`` above the current angle's), recall starts at that angle (issue 17:
    # a known room entered in exploration at a wrong angle is otherwise never recognised;
    # docs/decisions.md, chapter 6). The search counts only the units of earlier visits:
    # those stored on this visit were stored at this visit's angle.
    explore_search: bool = True
    # exploration also recognises a known room at its current angle by orientation mode's
    # recall rule (the earlier visits' units' running average at least 1.0 there, settled
    # by ``orientation_margin``), not only above exploration's own 3.0 (issue 17)
    explore_recognises: bool = True
    # recall mode keeps the search's running averages too, and moves to another angle when
    # that angle's average reaches recall mode's threshold (1.0) and exceeds the locked
    # angle's by ``revise_margin`` (issue 17: a lock at a corner's 90 degree twin is
    # otherwise kept for good; docs/decisions.md, chapter 6)
    recall_search: bool = True
    revise_margin: float = 0.5
    # a provisional goal disproved on arrival (no camera signal) discredits the angle that
    # recalled it: the angle moves to the rival (more than one search step away, not yet
    # discredited) at which most units have fired this visit, dropping what it recalled
    # (issue 17: in a room with rotational twins -- a corner matches a corner turned by 90
    # or 180 degrees -- the robot otherwise returns to the twin's goal for good; a rat
    # that finds no platform at one quadrant searches another; docs/decisions.md,
    # chapter 6). False: a disproved goal only deletes the goal (6.2.1).
    disproved_goal_revises: bool = True
    discredit_steps: int = 10  # time steps a discredit lasts (then the angle may return)
    # orientation mode goes to recall only once the chosen angle's running average exceeds
    # that of every angle more than one search step from it by this much: two angles tied
    # (a corner matches a corner of the room turned by 90 or 180 degrees) do not yet give
    # "the angle for which the maximum number of place units fire" (6.3), so the robot keeps
    # wall following until the map tells them apart (issue 17; docs/decisions.md, chapter
    # 6). 0: the thesis's transition.
    orientation_margin: float = 0.5
    # no unit fires, in any mode, while the map holds fewer than 2 established lines (6.3's
    # problem 3: "a small map consisting of, say, one line feature will be a fragment of
    # many stored maps"; issue 17: a map that fell back to one line in recall mode made 9-18
    # units fire, most of them another room's). False: only orientation mode is gated.
    gate_all_modes: bool = True
    # the search round the recalled goal (issue 17, a departure; docs/decisions.md, chapter
    # 6, "The search round a recalled goal"): a provisional goal reached with no camera
    # signal is not deleted at once. The robot first visits ``search_points`` points
    # ``search_radius`` round it (the first straight on, then round the ring), each by the
    # same shortest-path move as the goal; only when the camera has seen none of them is
    # the goal disproved. A recalled goal carries the map-maker's pose error from training
    # (0.1-0.4 m in the physical world), and a miss by that much is not a wrong goal; a
    # rat that does not find the platform searches where it expected it. 0: the goal is
    # disproved on arrival (6.2.1, the thesis's letter).
    search_points: int = 6
    search_radius: float = 0.3  # m
    # at most this many search moves between two deletions of a goal: a pooled goal that
    # keeps moving more than goal_exclusion restarts the ring, and would otherwise be
    # searched round for good
    search_max_moves: int = 12


@dataclass
class StepInfo:
    """What one time step did."""

    step: int
    mode: str  # the mode after this step's transition
    phi: float  # the rotational angle used (rad)
    map_fraction: float  # readings ascribed / readings this scan
    map_quality: float  # its running average
    firing: np.ndarray  # indices of the units that fired
    recall_quality: float
    lines: int  # confirmed line features
    trained: int  # index of the unit trained this step, or -1
    pose: np.ndarray  # the robot's pose estimate (map-maker frame)
    goal_directed: bool = False
    searching: bool = False  # the goal-directed move heads for a search point round the goal
    goal_estimate: np.ndarray | None = None  # the provisional (recalled) goal, map frame


def established_lines(features, params: ControlParams, xy=None) -> np.ndarray:
    """The lines the hippocampus receives ``(L, 2, 2)`` (chapter 6's neocortex, our choice).

    Line features with at least ``min_line_points`` readings and ``min_line_length``; an
    end running past a corner (where another line, at more than 30 degrees, crosses it
    within ``corner_overhang`` of that end) is cut at the corner; and, seen from ``xy``,
    a line hidden entirely behind another (both ends and the middle) -- a multipath image
    behind a specular wall -- is left out.

    Parameters
    ----------
    features : list of Feature
        The map-maker's features (m, its frame); only lines are used.
    params : ControlParams
        ``min_line_points``, ``min_line_length`` (m) and ``corner_overhang`` (m).
    xy : array_like, shape (2,), optional
        The robot's position (m, map-maker's frame); without it no line is hidden.

    Returns
    -------
    ndarray, shape (L, 2, 2)
        Line segments (m, map-maker's frame).
    """
    segs = [f.segment.copy() for f in features if f.kind == "line"
            and len(f.points) >= params.min_line_points and f.length >= params.min_line_length]
    lines = np.array(segs, float).reshape(-1, 2, 2)
    n = len(lines)
    if n < 2:
        return lines
    out = lines.copy()
    for i in range(n):
        a, b = lines[i]
        e = b - a
        li = float(np.hypot(*e))
        for j in range(n):
            if j == i:
                continue
            c, d = lines[j]
            f = d - c
            den = e[0] * f[1] - e[1] * f[0]
            lj = float(np.hypot(*f))
            if abs(den) < np.sin(np.radians(30.0)) * li * lj:
                continue
            w = c - a
            t = (w[0] * f[1] - w[1] * f[0]) / den  # along i, 0..1 on the segment
            u = (w[0] * e[1] - w[1] * e[0]) / den  # along j
            m = params.corner_overhang
            if not (-m / lj <= u <= 1 + m / lj):
                continue
            corner = a + t * e
            if 0.0 < t < 1.0 and (1.0 - t) * li <= m and t > 0.5:
                out[i, 1] = corner  # the b end runs past the corner
            elif 0.0 < t < 1.0 and t * li <= m and t < 0.5:
                out[i, 0] = corner
    lines = out
    if xy is not None:
        s = np.asarray(xy, float)
        probe = np.concatenate([lines[:, 0], lines[:, 1], lines.mean(axis=1)])  # (3L, 2)
        reach = s + (probe - s) * (1.0 - 0.05 / np.maximum(np.hypot(*(probe - s).T), 0.05)
                                   )[:, None]
        cross = geometry.segments_intersect(np.repeat(s[None], len(probe), 0), reach,
                                            lines[:, 0], lines[:, 1])
        own = np.tile(np.arange(n), 3)
        cross[np.arange(len(probe)), own] = False
        hidden = cross.any(axis=1).reshape(3, n).all(axis=0)
        lines = lines[~hidden]
    return lines


class ControlSystem:
    """The neocortex (map-maker), the hippocampus and the behavioural modes (figure 6.2).

    One instance is one visit to a room: the map-maker starts empty in the frame of the
    robot's start pose; the ``hippocampus`` is shared across visits.

    Parameters
    ----------
    hippocampus : Hippocampus
        The place units, shared across visits.
    params : ControlParams, optional
        Default: ``ControlParams()``.
    """

    def __init__(self, hippocampus: Hippocampus, params: ControlParams | None = None):
        self.params = params or ControlParams()
        self.hippocampus = hippocampus
        self.mapper = LeeRecceMapper(self.params.ekf.mapper)
        self.overlay = Overlay(self.params.recall)
        self.follower = WallFollower(self.params.follow)
        self.mode = ORIENTATION
        self.phi = 0.0
        self.map_avg = RunningAverage(self.params.modes.keep)
        self.recall_avg = RunningAverage(self.params.modes.keep)
        self.goal: np.ndarray | None = None  # confirmed: seen by the camera this visit
        self.x: np.ndarray | None = None  # pose estimate in the map-maker's frame
        self.p = np.zeros((3, 3))
        self._prev_odo: np.ndarray | None = None
        self._prev_x: np.ndarray | None = None
        self._pending_goal: float | None = None  # fraction along the last move
        self._plan: list[Command] = []
        self._plan_source = "follower"
        self.steps = 0
        self._last_scan = (np.zeros(0), np.zeros(0))
        # orientation mode: running average of the units firing at each angle (6.3)
        self.angle_avg = np.zeros(self.hippocampus.params.head_directions)
        self._best = 0
        self._counted = 0  # orientation steps at which firing was counted
        self._last_search = np.zeros((self.hippocampus.params.head_directions, 0))
        self.revisions = 0  # recall-mode angle revisions (recall_search)
        # units fired at each angle so far this visit (the head-direction search's counts,
        # summed), and the angles a disproved goal discredited (disproved_goal_revises)
        self.angle_evidence = np.zeros(self.hippocampus.params.head_directions)
        self._units_before = self.hippocampus.trained  # units of earlier visits
        self._discredited_at = np.full(self.hippocampus.params.head_directions, -np.inf)
        self._angle_goal: dict[int, np.ndarray] = {}  # the goal each angle last recalled
        # the search round a provisional goal reached with no camera signal (search_points):
        # the goal it started from and the search points not yet visited (map frame)
        self._search_anchor: np.ndarray | None = None
        self._search_left: list[np.ndarray] = []
        self._search_moves = 0  # search moves since a goal was last deleted or dropped

    # -- the neocortex -------------------------------------------------------------------
    def confirmed_lines(self) -> np.ndarray:
        """The map-maker's line features ``(L, 2, 2)`` (m, its frame).

        Returns
        -------
        ndarray, shape (L, 2, 2)
        """
        segs = [f.segment for f in self.mapper.features if f.kind == "line"]
        return np.array(segs, float).reshape(-1, 2, 2)

    def hippocampus_lines(self) -> np.ndarray:
        """The established confirmed lines ``(L, 2, 2)``: those the hippocampus receives.

        Returns
        -------
        ndarray, shape (L, 2, 2)
            Line segments (m, map-maker's frame; :func:`established_lines`).
        """
        return established_lines(self.mapper.features, self.params, self.x[:2])

    def local_map(self, phi: float | None = None, grid: Grid | None = None):
        """The confirmed map as the hippocampus receives it (6.1.3).

        Parameters
        ----------
        phi : float, optional
            Rotational angle (rad); default the current one.
        grid : Grid, optional
            The free-space map to convert (map-maker's frame); default the map-maker's.

        Returns
        -------
        LocalMap
            Robot-centred, rotated by ``phi``, with the confirmed goal if any.
        """
        hp = self.hippocampus.params
        g = self.mapper.grid() if grid is None else grid
        return egocentric_map(self.hippocampus_lines(), g, self.goal, self.x[:2],
                              self.phi if phi is None else phi, hp.resolution, hp.window)

    def merged_grid(self) -> Grid:
        """Confirmed and provisional free-space marks (for planning and map quality).

        Returns
        -------
        Grid
            Map-maker's frame (:meth:`Overlay.merged_grid`).
        """
        return self.overlay.merged_grid(self.mapper.grid())

    def camera_signal(self, fraction: float | None = None) -> None:
        """The overhead camera saw ARNE (6.1.2), ``fraction`` of the way along the last
        move (None: where it stands). The goal is set at the next scan's estimate.

        Parameters
        ----------
        fraction : float, optional
            Fraction in [0, 1] of the last move at which the camera saw the robot.
        """
        self._pending_goal = 1.0 if fraction is None else float(fraction)

    # -- one time step -------------------------------------------------------------------
    def process_scan(self, odometry, angles, ranges) -> StepInfo:
        """Fold one scan into the map and run the hippocampus and the modes (6.2, 6.3).

        Parameters
        ----------
        odometry : array_like, shape (3,)
            Odometry pose ``[x, y, heading]`` (m, rad, map-maker's frame: the start pose).
        angles : array_like, shape (B,)
            Sensor bearings (rad, robot frame).
        ranges : array_like, shape (B,)
            Readings (m; NaN for no echo).

        Returns
        -------
        StepInfo
        """
        prm = self.params
        self.overlay.now = self.steps
        odo = np.asarray(odometry, float)
        mp = prm.ekf.mapper
        rcds = extract_rcds(angles, ranges, mp.rcd_tolerance, mp.max_range)
        if self.x is None:
            self.x, self.p = odo.copy(), np.zeros((3, 3))
        else:
            self._prev_x = self.x.copy()
            self.x, self.p = ekf.predict(self.x, self.p,
                                         ekf.odometry_increment(self._prev_odo, odo), prm.ekf)
            if prm.localise:
                self.x, self.p, _ = ekf.update(self.x, self.p, rcds, self.mapper.features,
                                               prm.ekf)
        self._prev_odo = odo
        if self._pending_goal is not None and self.goal is None:
            a = self._prev_x if self._prev_x is not None else self.x
            self.goal = a[:2] + self._pending_goal * (self.x[:2] - a[:2])
            self.overlay.goal = None  # the confirmed goal supersedes any recalled one
        self._pending_goal = None
        report = self.mapper.add_scan(self.x, angles, ranges)
        self._last_scan = (np.asarray(angles, float), np.asarray(ranges, float))
        fraction = report.ascribed / report.rcds if report.rcds else 0.0
        grid = self.mapper.grid()
        lines = self.confirmed_lines()
        self.overlay.contradict(grid, lines, self.x[:2], float(self.x[2]), rcds)
        hip = self.hippocampus
        hlines = self.hippocampus_lines()
        counting = len(hlines) >= prm.modes.min_lines
        trained = -1
        if self.mode == EXPLORATION and prm.store_before_scoring:
            trained = self._store(grid)
        if self.mode == ORIENTATION:
            scores = self._orient(hlines, grid) if counting else np.zeros(hip.trained)
        elif counting or not prm.gate_all_modes:
            scores = self._scores_now(hlines, grid)
        else:  # a map of fewer than 2 lines is a fragment of many stored maps (6.3, 3)
            scores = np.zeros(hip.trained)
        firing = np.flatnonzero(scores > hip.params.fire_threshold)
        mq = self.map_avg.update(fraction)
        if self.mode == ORIENTATION:
            # recall quality is the running average of the firing at the best angle
            rq = self.recall_avg.value = float(self.angle_avg[self._best])
        else:
            rq = self.recall_avg.update(len(firing))
        recognised = False
        if self.mode == EXPLORATION and prm.explore_search and counting and hip.trained:
            best = self._search_averages(hlines, grid)
            n = hip.params.head_directions
            cur = self._angle_index()
            # a known room at another angle: the units of earlier visits fire there as
            # recall mode's revision asks (issue 17; docs/decisions.md, chapter 6)
            known = (best != cur and not self.discredited[best]
                     and self.angle_avg[best] >= prm.modes.recall_recall_quality
                     and self.angle_avg[best] > self.angle_avg[cur] + prm.revise_margin)
            # ... or at the current angle, by orientation mode's recall rule: the earlier
            # visits' units fire there at least 1.0 on average, settled against every rival
            # angle (issue 17, ``explore_recognises``)
            here = (prm.explore_recognises and best == cur and not self.discredited[cur]
                    and self.angle_avg[cur] >= prm.modes.recall_recall_quality
                    and self._angle_settled(prm.orientation_margin, cur))
            known = known or here
            if known or (self.angle_avg[best] > prm.modes.explored_recall_quality
                         and self.angle_avg[best] > rq):
                self.phi = float(2.0 * np.pi * best / n)  # recall at the recognised angle
                self._best = best
                rq = self.recall_avg.value = float(self.angle_avg[best])
                firing = np.flatnonzero(self._scores_now(hlines, grid)
                                        > hip.params.fire_threshold)
                recognised = known
        elif self.mode == RECALL and prm.recall_search and counting and hip.trained:
            # the angle locked on entering recall is revised when another angle's running
            # average of units firing rises above recall mode's entry threshold and above the
            # locked angle's (issue 17; docs/decisions.md, chapter 6): what the wrong angle
            # recalled is dropped
            best = self._search_averages(hlines, grid)
            n = hip.params.head_directions
            cur = self._angle_index()
            if (best != cur and not self.discredited[best]
                    and self.angle_avg[best] >= prm.modes.recall_recall_quality
                    and self.angle_avg[best] > self.angle_avg[cur] + prm.revise_margin):
                self.phi = float(2.0 * np.pi * best / n)
                self._best = best
                self.overlay.drop_recalled()
                self.revisions += 1
                rq = self.recall_avg.value = float(self.angle_avg[best])
                firing = np.flatnonzero(self._scores_now(hlines, grid)
                                        > hip.params.fire_threshold)
        if self.mode == ORIENTATION and counting:
            self._counted += 1
        if self.mode != ORIENTATION or self._counted >= prm.modes.min_counted_steps:
            mode = next_mode(self.mode, mq, rq, len(hlines), prm.modes)
            if (self.mode == ORIENTATION and mode == RECALL and prm.orientation_margin > 0
                    and not self._angle_settled(prm.orientation_margin)):
                mode = ORIENTATION
            self.mode = RECALL if recognised else mode
        if self.mode != ORIENTATION and len(firing):
            self._recall(firing, lines, grid)
        if self.mode == EXPLORATION and not prm.store_before_scoring:
            trained = self._store(grid)
        info = StepInfo(self.steps, self.mode, self.phi, fraction, mq, firing, rq, len(hlines),
                        trained, self.x.copy())
        info.goal_estimate = None if self.overlay.goal is None else self.overlay.goal.copy()
        self._decide(info)
        self.steps += 1
        return info

    def _scores_now(self, hlines, grid) -> np.ndarray:
        """Every unit's score for this step's map at the current angle (6.2.1): the thesis's
        score of :meth:`local_map`, or with a neighbourhood of poses the best over it."""
        hip = self.hippocampus
        if hip.params.faithful:
            return hip.scores(self.local_map(grid=grid))
        return hip.score_map(hlines, grid, self.x[:2], self.phi)

    def _store(self, grid) -> int:
        """Exploration mode: train a naive unit on this step's map (6.2.1, 6.3); its index,
        or -1 when none is left."""
        unit = self.hippocampus.train(self.local_map(grid=grid), step=self.steps)
        return -1 if unit is None else unit.index

    def _search_averages(self, lines, grid) -> int:
        """Update the per-angle running averages of the number firing (6.3); the best angle."""
        hip = self.hippocampus
        n = hip.params.head_directions
        phis = 2.0 * np.pi * np.arange(n) / n
        sc, offs, disp = hip.scores_at(lines, grid, self.x[:2], phis, poses=True)
        # units stored on this visit were stored at this visit's angle: only the units of
        # earlier visits say at which angle the remembered room matches (issue 17)
        older = sc[:, :self._units_before] > hip.params.fire_threshold
        fire = older.sum(axis=1)
        keep = self.params.modes.keep
        self.angle_avg = keep * self.angle_avg + (1.0 - keep) * fire
        self.angle_evidence += fire
        self._last_search = sc
        if self.params.disproved_goal_revises:
            self._note_angle_goals(older, phis, offs, disp)
        return int(np.lexsort((np.arange(n), -sc.sum(axis=1), -self.angle_avg))[0])

    def _angle_settled(self, margin: float, angle: int | None = None) -> bool:
        """Whether the chosen angle's (or ``angle``'s) running average exceeds that of every
        angle more than one search step away by ``margin`` (``orientation_margin``)."""
        n = len(self.angle_avg)
        k = np.arange(n)
        best = self._best if angle is None else angle
        d = np.abs(k - best)
        far = np.minimum(d, n - d) > 1
        rival = float(self.angle_avg[far].max()) if far.any() else 0.0
        return bool(self.angle_avg[best] >= rival + margin)

    def _note_angle_goals(self, older, phis, offs, disp) -> None:
        """Remember, for every angle at which units of earlier visits fire, the goal they
        would recall (map frame; the median over the units that stored one), so that a
        disproved goal's rival angle can head for its own goal at once."""
        goals = self.hippocampus.goals
        for a in np.flatnonzero(older.any(axis=1)):
            units = np.flatnonzero(older[a])
            units = units[np.isfinite(goals[units]).all(axis=1)]
            if not len(units):
                continue
            got = []
            for u in units:
                xy, phi = self.hippocampus.matched_pose(self.x[:2], phis[a], offs[a, u],
                                                        disp[a, u])
                got.append(from_egocentric(goals[u], xy, phi)[0])
            self._angle_goal[int(a)] = np.median(np.array(got), axis=0)

    def _angle_index(self) -> int:
        """The search step (0-31) of the current rotational angle."""
        n = len(self.angle_avg)
        return int(round(self.phi * n / (2.0 * np.pi))) % n

    @property
    def discredited(self) -> np.ndarray:
        """Which angles a disproved goal discredited within the last ``discredit_steps``.

        Returns
        -------
        ndarray of bool, shape (head_directions,)
        """
        return self.steps - self._discredited_at < self.params.discredit_steps

    def _discredit_angle(self) -> bool:
        """A disproved goal discredits the current angle (``disproved_goal_revises``).

        The current angle and its two neighbours are marked; the angle moves to the
        undiscredited rival more than one search step away at which most units have fired
        this visit (ties: the smaller angle), and what the old angle recalled is dropped.
        A mark lasts ``discredit_steps`` time steps (the goal may have been disproved by a
        pose error, not by a wrong angle); when every angle with any firing is discredited,
        the marks are cleared at once. Returns whether the angle moved.
        """
        n = len(self.angle_avg)
        cur = self._angle_index()
        k = np.arange(n)
        d = np.abs(k - cur)
        near = np.minimum(d, n - d) <= 1
        self._discredited_at[near] = self.steps
        ok = ~self.discredited & (self.angle_evidence > 0)
        if not ok.any():
            self._discredited_at[:] = -np.inf
            return False
        best = int(np.lexsort((k, -np.where(ok, self.angle_evidence, -1.0)))[0])
        self.phi = float(2.0 * np.pi * best / n)
        self._best = best
        self.overlay.drop_recalled()
        self.revisions += 1
        goal = self._angle_goal.get(best)
        bad = self.overlay.disproved[-1] if self.overlay.disproved else None
        if goal is not None and (bad is None or np.hypot(*(goal - bad))
                                 > self.params.recall.goal_exclusion):
            self.overlay.goal = goal.copy()  # the goal the new angle recalled last
        return True

    def _orient(self, lines, grid) -> np.ndarray:
        """Orientation mode's head-direction search (6.3), settled by running averages.

        All 32 angles are scored; the number of units firing at each angle enters that
        angle's running average (0.7/0.3, as 6.3's other averages), and the angle with the
        highest average is chosen (ties: the larger summed score this step, then the
        smaller angle). The chosen angle is locked when the robot leaves orientation mode.
        Returns the scores at the chosen angle.
        """
        hip = self.hippocampus
        if hip.trained == 0:
            return np.zeros(0)
        self._best = self._search_averages(lines, grid)
        self.phi = float(2.0 * np.pi * self._best / hip.params.head_directions)
        return self._last_search[self._best]

    def _recall(self, firing, lines, grid) -> None:
        """Merge the stored maps of the firing units as provisional elements (6.2.1)."""
        hip = self.hippocampus
        res = hip.params.resolution
        offs = disp = None
        if not hip.params.faithful:
            # each unit's map returns from the pose at which it matched (its best angle and
            # shift of the neighbourhood: docs/decisions.md, chapter 6)
            _, offs, disp = hip.scores_at(self.hippocampus_lines(), grid, self.x[:2],
                                          [self.phi], poses=True)
        all_l, all_c, all_m, goals = [], [], [], []
        for k in firing:
            stored = hip.units[int(k)].stored
            xy, phi = self.x[:2], self.phi
            if offs is not None:
                xy, phi = hip.matched_pose(xy, phi, offs[0, int(k)], disp[0, int(k)])
            ln, c, m, g = room_map(stored, xy, phi, res)
            all_l.append(ln)
            all_c.append(c)
            all_m.append(m)
            if g is not None and self.goal is None:
                goals.append(g)
        self.overlay.merge(np.concatenate(all_l), np.concatenate(all_c),
                           np.concatenate(all_m), np.array(goals).reshape(-1, 2), lines, grid)

    # -- behaviour -----------------------------------------------------------------------
    def _decide(self, info: StepInfo) -> None:
        angles, ranges = self._last_scan
        self.follower.observe(angles, ranges)
        self._plan, self._plan_source = [], "follower"
        goal = self.overlay.goal
        prm = self.params
        if self.mode != RECALL or self.goal is not None or goal is None:
            self._end_search()
            self._search_moves = 0
            return
        reached = prm.recall.goal_reached
        if self._search_anchor is not None and \
                np.hypot(*(goal - self._search_anchor)) > prm.recall.goal_exclusion:
            self._end_search()  # another goal was recalled
        if self._search_anchor is None and np.hypot(*(goal - self.x[:2])) <= reached:
            if prm.search_points <= 0:
                self._disprove()  # here, and the camera saw nothing
                return
            self._search_anchor = goal.copy()
            ring = float(self.x[2]) + 2.0 * np.pi * np.arange(prm.search_points) \
                / prm.search_points
            self._search_left = [goal + prm.search_radius * np.array([np.cos(a), np.sin(a)])
                                 for a in ring]
        grid = self.merged_grid()
        cmds = []
        while self._search_anchor is not None and self._search_left:
            point = self._search_left[0]
            if np.hypot(*(point - self.x[:2])) > reached:
                cmds = self.goal_commands(grid, point)
                if cmds:
                    break
            self._search_left.pop(0)  # visited, or no move leads there
        if self._search_anchor is not None and (
                not self._search_left or self._search_moves >= prm.search_max_moves):
            self._end_search()
            self._disprove()  # the search found no camera signal either
            return
        if self._search_anchor is None:
            cmds = self.goal_commands(grid, goal)
        if cmds:
            self._plan, self._plan_source = cmds, "goal"
            info.goal_directed = True
            info.searching = self._search_anchor is not None
            self._search_moves += int(info.searching)

    def _end_search(self) -> None:
        self._search_anchor, self._search_left = None, []

    def _disprove(self) -> None:
        """The provisional goal is not where the robot looked: delete it (6.2.1), and with
        ``disproved_goal_revises`` discredit the angle that recalled it."""
        self._search_moves = 0
        self.overlay.disprove_goal()
        if self.params.disproved_goal_revises:
            self._discredit_angle()

    def goal_commands(self, grid: Grid, goal) -> list[Command]:
        """One step along the shortest free-space path to ``goal`` (6.3), straight to the point
        one step (30 cm) along it.

        The path is the distance-transform planner's (4.5.4) through free cells (then,
        failing that, free or dangerous cells); with no path at all, the straight line.
        The move is shortened to keep ``safety`` clear of the last scan's echoes.

        Parameters
        ----------
        grid : Grid
            The merged free-space map (map-maker's frame).
        goal : array_like, shape (2,)
            The goal (m, map-maker's frame).

        Returns
        -------
        list of Command
            A turn (if needed) and a forward move; empty if the move would be shorter than
            ``min_step``.
        """
        prm = self.params
        here = self.x[:2]
        path = None
        for marks in ((FREE,), (FREE, DANGEROUS)):
            g = Grid(grid.origin, grid.resolution, grid.marks.copy())
            i, j, ok = g.cell_of(np.array([here, goal]))
            g.marks[i[ok], j[ok]] = FREE
            path = plan_path(g, here, goal, passable_marks=marks)
            if path is not None:
                break
        pts = np.vstack([here, np.asarray(goal, float)]) if path is None or len(path) < 2 \
            else np.vstack([here, path[1:-1], goal])
        arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
        # the point one step along the path (or the goal, when nearer)
        target = np.array([np.interp(min(prm.step, arc[-1]), arc, pts[:, c]) for c in (0, 1)])
        d = float(np.hypot(*(target - here)))
        d = min(d, prm.step)
        rel = float(geometry.wrap_angle(np.arctan2(*(target - here)[::-1]) - self.x[2]))
        angles, ranges = self._last_scan
        room = self.follower.path_clearance(self.follower.points(angles, ranges), rel)
        d = min(d, room - prm.safety)
        if d < prm.min_step:
            return []
        cmds = [Command.turn(rel)] if abs(rel) > 1e-4 else []
        return cmds + [Command.forward(d)]

    def next_command(self) -> Command | None:
        """The next motion: the goal-directed plan's in recall mode, else the wall follower's.

        Returns
        -------
        Command or None
            None when this time step's motion is done.
        """
        if self._plan_source == "goal":
            return self._plan[0] if self._plan else None
        return self.follower.next_command()

    def outcome(self, cmd: Command, measured: float, bumped: bool = False) -> None:
        """Report the result of :meth:`next_command`.

        Parameters
        ----------
        cmd : Command
            The command carried out.
        measured : float
            What the encoders measured (m for a move, rad for a turn).
        bumped : bool
            Whether a move ended on a bump.
        """
        if self._plan_source == "goal":
            self._plan.pop(0)
            if bumped:
                self._plan = []
                if self._search_anchor is not None and self._search_left:
                    self._search_left.pop(0)  # a search point behind an unseen obstacle
        else:
            self.follower.outcome(cmd, measured, bumped)


# ---- closed-loop sessions on the simulated robot ------------------------------------------
@dataclass
class SessionResult:
    """One visit to a room, step by step (index = step)."""

    environment: str
    start: list
    infos: list[StepInfo]
    true_poses: np.ndarray  # (N, 3) at each scan
    path: np.ndarray  # (M, 2) true positions after every motion, from the start
    goal_step: int | None  # steps taken when the camera first saw ARNE (0: at the start)
    system: ControlSystem

    @property
    def modes(self) -> list[str]:
        """The mode after each step.
        """
        return [i.mode for i in self.infos]

    @property
    def path_length(self) -> float:
        """Distance driven (m), up to the goal if it was reached."""
        return float(np.hypot(*np.diff(self.path, axis=0).T).sum()) if len(self.path) > 1 \
            else 0.0


def run_session(env, start, hippocampus: Hippocampus, steps: int, seed: int, *,
                params: ControlParams | None = None, stop_at_goal: bool = False,
                trace_path=None, header_extra: dict | None = None, robot=None,
                on_step=None, ideal_odometry: bool = False, world=None,
                system: ControlSystem | None = None) -> SessionResult:
    """ARNE placed in ``env`` at true pose ``start`` for ``steps`` time steps (closed loop).

    The map-maker's frame is the start pose (odometry begins at ``[0, 0, 0]``): the robot
    does not know where in the room it was put. The overhead camera (the room's ``goal``
    and ``goal_radius``) watches continuously; with ``stop_at_goal`` the visit ends when
    it first sees ARNE. ``on_step(k, info, system)`` is called after every step. With
    ``trace_path`` the visit is written as a simulated trace
    whose scan records add ``mode`` and ``firing`` keys. ``ideal_odometry`` (a diagnostic,
    never the default) gives the map-maker the true motion instead of the encoders'.
    ``world`` (a :class:`thesis_lib.sonar.worlds.World`) gives the robot's sonar and the
    trace header's world keys; without it (or a ``robot``) the sonar is the model world's.
    ``system`` drives the visit with a control system already set up (its own hippocampus
    and params; the tests put one in recall mode with a provisional goal) instead of a new
    one.

    Parameters
    ----------
    env : Environment
        The room (m, room frame).
    start : array_like, shape (3,)
        True start pose ``[x, y, heading]`` (m, rad, room frame).
    hippocampus : Hippocampus
    steps : int
        Time steps (scans) to run.
    seed : int
        Seed of the simulated robot (and recorded in the trace header).
    params : ControlParams, optional
    stop_at_goal : bool
    trace_path : str or Path, optional
    header_extra : dict, optional
        More trace header keys.
    robot : SimulatedArne, optional
        The robot to drive instead of a new one.
    on_step : callable, optional
    ideal_odometry : bool
    world : World, optional
    system : ControlSystem, optional

    Returns
    -------
    SessionResult
    """
    from thesis_lib.robot.arne import SimulatedArne

    if system is None:
        params = params or ControlParams()
        system = ControlSystem(hippocampus, params)
    else:
        params = system.params
    if robot is None:
        robot = SimulatedArne(env, start, seed,
                              sonar=world.sonar(env) if world is not None else None)
    if world is not None:
        header_extra = {**world.header(), **(header_extra or {})}
    fp = params.follow
    odo = np.zeros(3)
    radius = params.camera.radius if params.camera.radius is not None else \
        (env.goal_radius or 0.15)
    seen = camera_sees(robot.true_pose, robot.true_pose, env.goal, radius)
    goal_step = 0 if seen else None
    if seen:
        system.camera_signal(None)
    writer = None
    if trace_path is not None:
        header = trace.make_header("simulated", environment=env.name, seed=int(seed),
                                   start_pose=[float(v) for v in start],
                                   **(header_extra or {}))
        writer = trace.TraceWriter(trace_path, header)
        if seen:
            writer.write({"record": "goal", "step": 0, "t": 0.0,
                          "brightness": params.camera.brightness})
    infos, poses, path = [], [], [np.array(robot.true_pose[:2])]
    try:
        for k in range(steps):
            if stop_at_goal and goal_step is not None:
                break
            sc = robot.scan(fp.readings, fp.spacing, 0.0)
            poses.append(np.array(robot.true_pose))
            info = system.process_scan(odo, sc.angles, sc.ranges)
            infos.append(info)
            if writer is not None:
                writer.write(trace.scan_record(
                    k, robot.clock(), odo, sc.angles, sc.ranges, pose=info.pose,
                    true_pose=robot.true_pose, mode=info.mode,
                    firing=[int(u) for u in info.firing]))
            while (cmd := system.next_command()) is not None:
                before = np.array(robot.true_pose)
                bumped = False
                if cmd.kind == "forward":
                    res = robot.move(cmd.value)
                    measured, bumped = res.measured, res.bumped
                else:
                    measured = robot.turn(cmd.value)
                odo = dead_reckon(odo, cmd.kind, measured)
                if ideal_odometry:
                    rel = geometry.to_robot(start, robot.true_pose[None, :2])[0]
                    odo = np.array([rel[0], rel[1],
                                    float(geometry.wrap_angle(robot.true_pose[2] - start[2]))])
                system.outcome(cmd, measured, bumped)
                path.append(np.array(robot.true_pose[:2]))
                if writer is not None:
                    writer.write(trace.move_record(k, robot.clock(), cmd.kind, cmd.value,
                                                   measured, odo, bumped=bumped))
                if goal_step is None and camera_sees(before, robot.true_pose, env.goal,
                                                     radius):
                    goal_step = k + 1
                    frac = _closest_fraction(before[:2], robot.true_pose[:2], env.goal)
                    system.camera_signal(frac)
                    if writer is not None:
                        writer.write({"record": "goal", "step": k, "t": round(robot.clock(), 3),
                                      "brightness": params.camera.brightness})
                    if stop_at_goal:
                        break
            if on_step is not None:
                on_step(k, info, system)
        if writer is not None:
            writer.end(len(infos), "completed")
    finally:
        if writer is not None:
            writer.close()
    return SessionResult(env.name, [float(v) for v in start], infos,
                         np.array(poses).reshape(-1, 3), np.array(path).reshape(-1, 2),
                         goal_step, system)


def _closest_fraction(p, q, g) -> float:
    d = np.asarray(q, float) - np.asarray(p, float)
    dd = float(d @ d)
    if dd <= 0:
        return 1.0
    return float(np.clip((np.asarray(g, float) - p) @ d / dd, 0.0, 1.0))


def replay_scans(scans, hippocampus: Hippocampus, params: ControlParams | None = None,
                 on_step=None):
    """Feed a recorded run's scans to a fresh control system (the 6.4 trace-file runs).

    Odometry is re-based to the first scan's (the map-maker's frame is the start pose).
    Yields ``(info, system)`` after every scan; the robot's motion is the recorded one.

    Parameters
    ----------
    scans : iterable of Scan
        The recorded scans (odometry in m, rad; bearings in rad, robot frame; ranges in m).
    hippocampus : Hippocampus
    params : ControlParams, optional
    on_step : callable, optional
        Called as ``on_step(k)`` after scan ``k``.

    Yields
    ------
    info : StepInfo
    system : ControlSystem
    """
    system = ControlSystem(hippocampus, params)
    o0 = None
    for k, sc in enumerate(scans):
        odo = np.asarray(sc.odometry, float)
        if o0 is None:
            o0 = odo.copy()
        rel = geometry.to_robot(o0, odo[None, :2])[0]
        based = np.array([rel[0], rel[1], float(geometry.wrap_angle(odo[2] - o0[2]))])
        info = system.process_scan(based, sc.angles, sc.ranges)
        if on_step is not None:
            on_step(k)
        yield info, system


__all__ = ["ControlParams", "ControlSystem", "StepInfo", "SessionResult", "run_session",
           "replay_scans"]
