"""Franka Panda motion planning with mplib (RRT-Connect, IK, FCL) through the grasp and key poses.

Collision world: the table (a box under z = 0), the target mesh, the tool mesh until it is grasped (then
attached to ``panda_hand`` at the grasp), other objects as meshes or as a point cloud. During the tool's
interaction segments (pre-X → post-X) collisions between the tool and the target are allowed — a cut or
a pound is contact by definition — while the arm itself still avoids the target.

Sequence: start → pre-grasp (``pregrasp_distance`` back along the approach) → grasp (straight line) →
lift the tool (``retreat_height`` up) → each end-effector key pose. If a step fails, the next (grasp
candidate, key-pose variant) pair is tried until ``timeout`` (default 60 s, as the paper); pairs that fail a
cheap screen (tool under the table, the carried tool into an obstacle, out of reach, no collision-free IK)
are skipped before any RRT.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from services.common.errors import InvalidInputError
from services.common.robot import ARM_JOINTS, HAND_LINKS, SRDF, URDF, start_configuration
from services.planner.config import MotionSettings
from services.planner.grasps import Grasp

PANDA_REACH = 0.855 + 0.105  # m, shoulder to grasp point, fully stretched
SHOULDER = np.array([0.0, 0.0, 0.333])
TABLE = ((-0.25, 1.05), (-0.65, 0.65))  # m, the table top's (x, y) extent in the base frame


@dataclass
class Trajectory:
    """Joint trajectory: ``positions`` (T, 7) rad of ``joint_names``, ``times`` (T,) s; ``segments`` name
    the index ranges [start, end) of each motion."""

    joint_names: list[str]
    positions: np.ndarray
    times: np.ndarray
    segments: list[tuple[str, int, int]] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {
            "joint_names": self.joint_names,
            "positions": self.positions.tolist(),
            "times": self.times.tolist(),
            "segments": [{"name": n, "start": a, "end": b} for n, a, b in self.segments],
        }


def _hand_position(q: np.ndarray) -> np.ndarray:
    """(3,) m, base frame: the ``panda_hand`` origin at arm joints ``q`` (7,), by the process's shared
    :func:`services.planner.check.panda_model`."""
    from services.planner.check import panda_model  # check imports this module

    return panda_model().fk(np.asarray(q)[:7])["panda_hand"][:3, 3]


def slowed(
    traj: Trajectory, limits: dict[str, float], hand_position: Callable[[np.ndarray], np.ndarray]
) -> Trajectory:
    """``traj`` with each segment named in ``limits`` (name → the hand's top speed, m/s) resampled so the
    hand (``hand_position(q (7,)) → (3,)``, m) moves at most that fast between samples; the time step stays
    the trajectory's and the new samples lie on the straight joint-space line between the old ones (so
    the path is the one planned, walked slower). Other segments are unchanged; indices shift."""
    if not limits or not any(n in limits for n, _, _ in traj.segments):
        return traj
    P = traj.positions
    dt = float(np.median(np.diff(traj.times))) if len(traj.times) > 1 else 0.05
    rows, segs, n = [P[:1]], [], 1
    for name, a, b in traj.segments:
        start = n  # the index of the segment's first new sample
        vmax = limits.get(name)
        for i in range(max(a, 1), b):
            if vmax is None or vmax <= 0:
                rows.append(P[i : i + 1])
                n += 1
                continue
            d = float(np.linalg.norm(hand_position(P[i]) - hand_position(P[i - 1])))
            k = max(1, int(np.ceil(d / (vmax * dt) - 1e-9)))
            u = (np.arange(1, k + 1) / k)[:, None]
            rows.append(P[i - 1] + u * (P[i] - P[i - 1]))
            n += k
        segs.append((name, 0 if a == 0 else start, n))  # [start, end) as _concat names them
    Q = np.concatenate(rows)
    return Trajectory(traj.joint_names, Q, np.arange(len(Q)) * dt, segs)


@dataclass
class MotionResult:
    success: bool
    trajectory: Trajectory | None
    grasp: Grasp | None
    ee_poses: list[tuple[str, np.ndarray]]
    variant: int | None
    failures: list[dict]  # the motion-planned pairs that failed: attempt, grasp, variant, step, reason
    elapsed: float
    finger_opening: float | None = None
    # Pairs the cheap screen (PairScreen) rejected before any motion planning: step, reason, pairs (count).
    screened: list[dict] = field(default_factory=list)

    def failure_summary(self, n: int = 3) -> str:
        """The last ``n`` planned pairs' failures, then the screen's ``n`` commonest rejections."""
        parts = [f"{f['step']}: {f['reason']}" for f in self.failures[-n:]]
        parts += [f"{f['step']}: {f['reason']} ({f['pairs']} pairs)" for f in self.screened[:n]]
        return "; ".join(parts)


def _pose(T: np.ndarray):
    from mplib import Pose

    q = Rotation.from_matrix(T[:3, :3]).as_quat()  # x, y, z, w
    return Pose(p=T[:3, 3], q=[q[3], q[0], q[1], q[2]])


def _bvh(mesh: trimesh.Trimesh):
    import mplib.collision_detection.fcl as fcl

    m = fcl.BVHModel()
    m.begin_model()
    m.add_sub_model(
        vertices=np.asarray(mesh.vertices, dtype=np.float64), faces=np.asarray(mesh.faces, dtype=np.int32)
    )
    m.end_model()
    return m


def reach_problem(T_world_ee: np.ndarray, table_z: float = 0.0) -> str | None:
    """A reason why the Panda cannot reach this hand pose — grasp point beyond its reach, or the hand pointing
    upwards near the table top at ``table_z`` (the wrist would have to be below the fingers) — or None."""
    tcp = T_world_ee[:3, :3] @ [0.0, 0.0, 0.105] + T_world_ee[:3, 3]
    d = float(np.linalg.norm(tcp - SHOULDER))
    if d > PANDA_REACH:
        return f"grasp point at {d:.2f} m from the shoulder is beyond the Panda's reach ({PANDA_REACH:.2f} m)"
    if T_world_ee[2, 2] > 0.5 and T_world_ee[2, 3] < table_z + 0.08:
        return "the hand would point upwards within 0.08 m of the table (wrist under the table)"
    return None


def tool_under_table(
    M: np.ndarray, tool_points: np.ndarray, tolerance: float = 0.002, table_z: float = 0.0
) -> str | None:
    """Why the tool moved by key pose ``M`` (4, 4) would be inside the table (its lowest point below
    z = ``table_z`` − ``tolerance``), or None."""
    z = float((tool_points @ M[:3, :3].T + M[:3, 3])[:, 2].min()) - table_z
    return None if z >= -tolerance else f"the tool would be {1000 * -z:.0f} mm inside the table"


class IKScreen:
    """Collision-aware IK feasibility of one hand pose, cheap enough for the closed loop's feasibility check
    (``services.planner.feasibility``) to try many (grasp, variant) pairs: CLIK from the start
    configuration, then from random ones, stopping at the first solution within the joint
    limits whose arm is clear of the table, the target and the obstacles (the tool is left out: it moves
    with the hand). ``screen(T_world_ee)`` → None, or why no solution was found."""

    def __init__(self, planner, start_q: np.ndarray, seed: int = 0, tries: int = 20) -> None:
        self.pl, self.q0, self.tries = planner, np.asarray(start_q, dtype=np.float64), tries
        self.rng = np.random.default_rng(seed)
        self.last: np.ndarray | None = None  # the last solution found (9,)
        self.idx = planner.link_name_2_idx[planner.move_group]
        lim = np.array([np.ravel(x)[:2] for x in planner.pinocchio_model.get_joint_limits()[:7]])
        self.lo, self.hi = lim[:, 0], lim[:, 1]

    def __call__(self, T_world_ee: np.ndarray) -> str | None:
        pl, pose = self.pl, _pose(T_world_ee)
        hit: str | None = None
        # The last solution first: a pair's poses (pre-grasp, grasp, pre-X, post-X) are near each other.
        inits = [self.last] if self.last is not None else []
        for k in range(self.tries):
            init = self.q0.copy()
            if k:
                init[:7] = self.rng.uniform(self.lo, self.hi)
            inits.append(init)
        for init in inits[: self.tries]:
            q, ok, _ = pl.pinocchio_model.compute_IK_CLIK(self.idx, pose, init, [])
            if not ok or not pl.wrap_joint_limit(q):
                continue
            pl.planning_world.set_qpos_all(q[pl.move_group_joint_indices])
            coll = pl.planning_world.check_collision()
            if not coll:
                self.last = q.copy()
                return None
            c = coll[0]
            hit = f"{c.link_name1 or c.object_name1} would hit {c.object_name2 or c.link_name2}"
        return f"no collision-free IK solution ({hit})" if hit else "no IK solution (out of reach)"


class ToolClearance:
    """Whether the tool, carried to an object-level key pose ``M`` (4, 4, world), is clear of the scene:
    of the obstacle meshes at every key pose, of the target before the interaction (the planner allows
    tool–target contact from the second key pose on, see ``PandaPlanner._attempt``) and of the observed
    point cloud (a point within ``cloud_margin`` m of the tool's surface, or inside a closed tool, is in a
    1 cm voxel the tool enters). A cheap stand-in for the attached tool in the attempt's collision world,
    checked once per variant."""

    def __init__(
        self,
        tool: trimesh.Trimesh,
        target: trimesh.Trimesh | None,
        obstacles: Sequence[trimesh.Trimesh] = (),
        cloud: np.ndarray | None = None,
        cloud_margin: float = 0.005,
    ) -> None:
        self.tool = tool
        self.others = trimesh.collision.CollisionManager()
        for i, m in enumerate(obstacles):
            self.others.add_object(f"obstacle{i}", m)
        self.target = trimesh.collision.CollisionManager()
        if target is not None:
            self.target.add_object("target", target)
        self.cloud = None if cloud is None or not len(cloud) else np.asarray(cloud, dtype=np.float64)
        self.margin = cloud_margin
        self._scene = None

    def _cloud_hit(self, M: np.ndarray) -> float | None:
        """The nearest cloud point's distance (m) to the tool moved by ``M`` when it is in the tool's way."""
        import open3d as o3d

        if self._scene is None:
            self._scene = o3d.t.geometry.RaycastingScene()
            self._scene.add_triangles(
                o3d.core.Tensor(np.asarray(self.tool.vertices, np.float32)),
                o3d.core.Tensor(np.asarray(self.tool.faces, np.uint32)),
            )
        Minv = np.linalg.inv(M)
        p = self.cloud @ Minv[:3, :3].T + Minv[:3, 3]  # the cloud in the tool's rest pose
        lo, hi = self.tool.bounds
        p = p[np.all((p >= lo - self.margin) & (p <= hi + self.margin), axis=1)]
        if not len(p):
            return None
        q = o3d.core.Tensor(p.astype(np.float32))
        d = self._scene.compute_distance(q).numpy()
        if self.tool.is_watertight:
            d = np.where(self._scene.compute_occupancy(q).numpy() > 0.5, 0.0, d)
        return float(d.min()) if float(d.min()) < self.margin else None

    def __call__(self, M: np.ndarray, before_interaction: bool) -> str | None:
        """Why the tool moved by ``M`` collides (a sentence), or None."""
        hit, names = self.others.in_collision_single(self.tool, transform=M, return_names=True)
        if hit:
            return f"the carried tool would hit {sorted(names)[0]}"
        if before_interaction and self.target.in_collision_single(self.tool, transform=M):
            return "the carried tool would hit the target before the interaction"
        if self.cloud is not None and len(self.tool.faces) and (d := self._cloud_hit(M)) is not None:
            return f"the carried tool would come within {1000 * d:.0f} mm of the point cloud"
        return None


class HandClearance:
    """Whether the hand and fingers at a key pose keep a distance from the target (a lift's fingers must
    not touch what they lift): the gripper's fill points (:meth:`GripperModel.fill_points`) against
    area-uniform samples of the target's surface (``n``, about 3 mm apart on a mug)."""

    def __init__(self, target: trimesh.Trimesh, n: int = 6000) -> None:
        self.target, self.n = target, n
        self.tree = self.gripper = None  # built at the first query: most tasks never ask

    def __call__(self, T_world_ee: np.ndarray, opening: float, clearance: float) -> float | None:
        """The nearest target point's distance (m) to the hand at ``T_world_ee`` with fingers at ``opening``
        (per finger, m) when it is under ``clearance``, else None."""
        if self.tree is None:
            from scipy.spatial import cKDTree

            from services.common.geometry import sample_surface
            from services.planner.grasps import GripperModel

            V, F = np.asarray(self.target.vertices), np.asarray(self.target.faces)
            self.tree, self.gripper = cKDTree(sample_surface(V, F, self.n, seed=0)[0]), GripperModel()
        near = np.inf
        for m, T in self.gripper.parts(T_world_ee, opening):
            d, _ = self.tree.query(
                self.gripper.fill_points(m) @ T[:3, :3].T + T[:3, 3], distance_upper_bound=clearance
            )
            near = min(near, float(d.min()))
        return near if near < clearance else None


def pair_order(n_grasps: int, n_variants: int, diagonal: int) -> list[tuple[int, int]]:
    """Every (grasp index, key-pose variant) pair of the ``n_grasps`` × ``n_variants`` grid, in the order
    they are tried: first the diagonal k → (k mod n_grasps, k) for k < ``diagonal`` (each ranked grasp with
    new variants), then the rest by variant, then grasp rank (a grasp that needs one particular spin of the
    key poses is found without waiting for the diagonal to pair them)."""
    out = [(k % n_grasps, k) for k in range(diagonal)]
    seen = set(out)
    out += [(g, v) for v in range(n_variants) for g in range(n_grasps) if (g, v) not in seen]
    return out


class PairScreen:
    """Cheap necessary conditions for a (grasp, key-pose variant) pair, checked before any motion is
    planned: the tool above the table at every key pose (:func:`tool_under_table`), every hand pose
    within reach (:func:`reach_problem`), with a ``clearance`` the carried tool clear of the scene at every
    key pose (:class:`ToolClearance`), with ``hand`` (a :class:`HandClearance` and ``variant`` → {key-pose
    name: clearance, m}) the hand that far from the target at those key poses and, with an ``ik`` screen,
    a collision-free IK solution for the pre-grasp, the grasp and each key pose (:class:`IKScreen`). ``key_poses(variant)`` → [(name, M)]
    object-level motions, computed once per variant; a variant whose motions repeat an earlier one's is
    reported as such (``motions`` → None) so it is not tried twice."""

    def __init__(
        self,
        key_poses: Callable[[int], list[tuple[str, np.ndarray]]],
        tool_points: np.ndarray,
        ik: IKScreen | None = None,
        table_z: float = 0.0,
        pregrasp_distance: float = 0.08,
        clearance: ToolClearance | None = None,
        hand: tuple[HandClearance, Callable[[int], dict[str, float]]] | None = None,
    ) -> None:
        self.key_poses, self.tool_pts, self.ik, self.hand = key_poses, tool_points, ik, hand
        self.table_z, self.pregrasp, self.clearance = table_z, pregrasp_distance, clearance
        self._motions: dict[int, list[tuple[str, np.ndarray]] | None] = {}
        self._under: dict[int, tuple[str, str] | None] = {}
        self._seen: set[bytes] = set()

    def motions(self, variant: int) -> list[tuple[str, np.ndarray]] | None:
        """The variant's object-level key poses, or None when an earlier variant had the same ones."""
        if variant not in self._motions:
            m = self.key_poses(variant)
            key = np.round(np.stack([M for _, M in m]), 5).tobytes()
            self._motions[variant] = None if key in self._seen else m
            self._seen.add(key)
        return self._motions[variant]

    def __call__(self, grasp: Grasp, variant: int, use_ik: bool = True) -> tuple[str, str] | None:
        """(step, reason) of the first condition this pair fails, or None (``use_ik`` False: the table and
        reach conditions only). ``variant`` must have motions."""
        motions = self._motions[variant]
        assert motions is not None
        if variant not in self._under:
            self._under[variant] = next(
                (
                    (n, r)
                    for n, M in motions
                    if (r := tool_under_table(M, self.tool_pts, table_z=self.table_z))
                ),
                None,
            )
            if self._under[variant] is None and self.clearance is not None:
                self._under[variant] = next(
                    ((n, r) for k, (n, M) in enumerate(motions) if (r := self.clearance(M, k == 0))),
                    None,
                )
        if (bad := self._under[variant]) is not None:
            return bad
        pre = grasp.T_world_ee.copy()
        pre[:3, 3] -= self.pregrasp * grasp.T_world_ee[:3, 2]
        poses = [("grasp", grasp.T_world_ee), *[(n, M @ grasp.T_world_ee) for n, M in motions]]
        for n, T in poses:
            if (r := reach_problem(T, self.table_z)) is not None:
                return n, r
        if self.hand is not None:
            near, clearances = self.hand
            for n, T in poses:
                c = clearances(variant).get(n, 0.0)
                if c > 0 and (d := near(T, grasp.width / 2, c)) is not None:  # the fingers closed on it
                    return (
                        n,
                        f"the hand would come within {1000 * d:.0f} mm of the target (keeps {1000 * c:.0f})",
                    )
        if use_ik and self.ik is not None:
            for n, T in [("pre-grasp", pre), *poses]:
                if (r := self.ik(T)) is not None:
                    return n, r
        return None


@dataclass
class _Where:
    """What one :meth:`PandaPlanner.plan` call plans in (world frame): the tool and target meshes, the
    other objects, the observed points, the table's extent and height, the tool grown by each transfer
    margin (largest first) and by the approach margin (None: no margin)."""

    tool: trimesh.Trimesh
    target: trimesh.Trimesh
    obstacles: Sequence[trimesh.Trimesh]
    point_cloud: np.ndarray | None
    table: tuple[tuple[float, float], tuple[float, float]]
    table_z: float
    carried: list[trimesh.Trimesh]
    approach: trimesh.Trimesh | None


class PandaPlanner:
    """One planning world per attempt (mplib setup costs ~15 ms)."""

    def __init__(self, cfg: MotionSettings | None = None) -> None:
        self.cfg = cfg or MotionSettings()
        try:
            import mplib  # noqa: F401
        except ImportError as exc:  # pragma: no cover
            raise ImportError("motion planning needs mplib: pip install 'grow2[planner]'") from exc

    def world(
        self,
        tool: trimesh.Trimesh | None,
        target: trimesh.Trimesh,
        obstacles: Sequence[trimesh.Trimesh],
        point_cloud: np.ndarray | None,
        table: tuple[tuple[float, float], tuple[float, float]],
        table_z: float = 0.0,
    ):
        """An mplib planner whose world holds the table (a box under z = ``table_z``), the tool (None: left
        out), the target, the obstacles and the point cloud (1 cm voxels); the base may touch the table."""
        import mplib
        import mplib.collision_detection.fcl as fcl
        from mplib import Pose

        pl = mplib.Planner(urdf=str(URDF), srdf=str(SRDF), move_group="panda_hand")
        (x0, x1), (y0, y1) = table
        box = fcl.Box([x1 - x0, y1 - y0, 0.04])
        pl.planning_world.add_object(
            fcl.FCLObject(
                "table",
                Pose(p=[(x0 + x1) / 2, (y0 + y1) / 2, table_z - 0.0205]),
                [fcl.CollisionObject(box)],
                [Pose()],
            )
        )
        for name, mesh in (
            ([("tool", tool)] if tool is not None else [])
            + [("target", target)]
            + [(f"obstacle{i}", m) for i, m in enumerate(obstacles)]
        ):
            pl.planning_world.add_object(self._fcl_object(name, mesh))
        if point_cloud is not None and len(point_cloud):
            pl.update_point_cloud(np.asarray(point_cloud, dtype=np.float64), resolution=0.01)
        # The robot base stands on the table: never a collision.
        acm = pl.planning_world.get_allowed_collision_matrix()
        acm.set_entry("table", "panda_link0", True)
        return pl

    @staticmethod
    def _fcl_object(name: str, mesh: trimesh.Trimesh):
        """A world-frame mesh as an mplib collision object (identity pose)."""
        import mplib.collision_detection.fcl as fcl
        from mplib import Pose

        return fcl.FCLObject(name, Pose(), [fcl.CollisionObject(_bvh(mesh))], [Pose()])

    def plan(
        self,
        start_q: np.ndarray,
        tool: trimesh.Trimesh,
        target: trimesh.Trimesh,
        grasps: Sequence[Grasp],
        key_poses: Callable[[int], list[tuple[str, np.ndarray]]],
        obstacles: Sequence[trimesh.Trimesh] = (),
        point_cloud: np.ndarray | None = None,
        table: tuple[tuple[float, float], tuple[float, float]] = TABLE,
        validator: Callable[[Trajectory, Grasp], str | None] | None = None,
        first: int = 0,
        table_z: float = 0.0,
        speed_limits: Callable[[int], dict[str, float]] | None = None,
        hand_clearance: Callable[[int], dict[str, float]] | None = None,
    ) -> MotionResult:
        """Plan start → grasp → key poses. ``key_poses(variant)`` returns the object-level motions
        [(name, M)], turned into end-effector poses M · T_world_ee(grasp). ``validator(trajectory, grasp)``
        (an independent re-check) may reject a planned trajectory with a reason; the attempt then counts as
        failed and the next grasp / variant is tried. Pairs come in :func:`pair_order`; each is screened
        (:class:`PairScreen`: table, reach, IK) before it is motion-planned, and at most ``max_attempts``
        are planned within ``timeout``. ``first``: the index in that order to start at (the feasibility
        check's reachable pair; the pairs before it failed its screen). ``speed_limits(variant)``: segment
        name → the hand's top speed (m/s) for the key poses that need a slow motion (see :func:`slowed`),
        applied before the ``validator`` sees the trajectory. ``hand_clearance(variant)``: key-pose name → how
        far (m) the hand and the fingers (closed on the tool) keep from the target there (screened, :class:`HandClearance`)."""
        cfg = self.cfg
        q = start_configuration(start_q)
        if not grasps:
            raise InvalidInputError("grasps", "no grasp candidates")
        t0 = time.perf_counter()
        if (why := self.start_problem(q, tool, target, obstacles, point_cloud, table, table_z)) is not None:
            fail = [{"attempt": 0, "step": "start", "reason": why}]
            return MotionResult(False, None, None, [], None, fail, time.perf_counter() - t0)
        failures: list[dict] = []
        screened: Counter = Counter()
        attempt = 0
        tool_pts = np.asarray(tool.vertices, dtype=np.float64)
        ik = IKScreen(self.world(None, target, obstacles, point_cloud, table, table_z), q, seed=cfg.seed)
        clear = ToolClearance(tool, target, obstacles, point_cloud)
        hand = None if hand_clearance is None else (HandClearance(target), hand_clearance)
        screen = PairScreen(key_poses, tool_pts, ik, table_z, cfg.pregrasp_distance, clear, hand)
        # The margins to try, largest first, grown once for every pair (see :meth:`_planned`).
        where = _Where(
            tool,
            target,
            obstacles,
            point_cloud,
            table,
            table_z,
            [grown(tool, m) for m in (cfg.tool_margin, cfg.tool_margin / 4) if m > 0],
            grown(tool, cfg.approach_margin) if cfg.approach_margin > 0 else None,
        )
        order = pair_order(len(grasps), cfg.variants, cfg.max_attempts)

        def result(ok: bool, *extra) -> MotionResult:
            out = [{"step": st, "reason": r, "pairs": c} for (st, r), c in screened.most_common()]
            return MotionResult(ok, *extra, failures, time.perf_counter() - t0, screened=out)

        for gi, variant in order[first:]:
            if time.perf_counter() - t0 >= cfg.timeout or attempt >= cfg.max_attempts:
                break
            if screen.motions(variant) is None:
                continue
            grasp = grasps[gi]
            if (bad := screen(grasp, variant)) is not None:
                screened[bad] += 1
                continue
            attempt += 1
            ee = [(n, M @ grasp.T_world_ee) for n, M in screen.motions(variant)]
            for replan in range(cfg.recheck_replans + 1):
                seed = cfg.seed + attempt + 1000 * replan  # replan 0: the seed it always had
                res = self._planned(q, where, grasp, ee, seed)
                if isinstance(res, Trajectory) and speed_limits is not None:
                    res = slowed(res, speed_limits(variant), _hand_position)
                if isinstance(res, Trajectory) and validator is not None and (why := validator(res, grasp)):
                    res = {"step": "re-check", "reason": why, "replans": replan}
                    if time.perf_counter() - t0 < cfg.timeout:
                        continue  # the pair is feasible, the path was not: plan it again, another seed
                break
            if isinstance(res, Trajectory):
                r = result(True, res, grasp, ee, variant)
                r.finger_opening = grasp.opening
                return r
            failures.append({"attempt": attempt, "grasp": gi, "variant": variant, **res})
        return result(False, None, None, [], None)

    def _planned(self, q, where: _Where, grasp: Grasp, ee, seed: int) -> Trajectory | dict:
        """One :meth:`_attempt` with mplib/OMPL seeded by ``seed``, the tool carried to the pre-pose grown by
        the first margin in ``where.carried`` (largest margin first) with which the pre-pose is reachable,
        else as it is: a pre-pose nearer something than 4 mm is planned to with 1 mm (a transfer planned
        with none grazed the dough and the scoop on cut scene 16 of bench/planning.py)."""
        import mplib

        for mesh in [*where.carried, None]:
            mplib.set_global_seed(seed)
            res = self._attempt(q, where, grasp, ee, mesh)
            if not (isinstance(res, dict) and mesh is not None and res["step"] == ee[0][0]):
                return res
        return res

    def start_problem(self, q, tool, target, obstacles, point_cloud, table, table_z=0.0) -> str | None:
        """Why the start configuration ``q`` (9,) cannot be planned from (the arm already touches the table,
        an object or the point cloud), or None."""
        pl = self.world(tool, target, obstacles, point_cloud, table, table_z)
        pl.planning_world.set_qpos_all(np.asarray(q, dtype=np.float64)[pl.move_group_joint_indices])
        coll = pl.planning_world.check_collision()
        if not coll:
            return None
        c = coll[0]
        return (
            f"the start configuration is in collision: {c.link_name1 or c.object_name1} touches "
            f"{c.object_name2 or c.link_name2}"
        )

    def _attempt(
        self, q, where: _Where, grasp: Grasp, ee, carried: trimesh.Trimesh | None = None
    ) -> Trajectory | dict:
        """One (grasp, variant) pair: pre-grasp, grasp, retreat, then each key pose; to the pre-grasp the
        arm keeps clear of ``where.approach`` (the tool grown by ``approach_margin``; None, or the pre-grasp
        not reachable so: the tool itself), to the first key pose the hand carries ``carried`` (the tool
        :func:`grown` by the margin; None: the tool itself). A trajectory, or the failed step."""
        cfg = self.cfg
        tool, approach = where.tool, where.approach
        q = q.copy()
        q[7:] = grasp.opening  # the fingers stay open at the grasp width (checked as such)
        pl = self.world(
            tool if approach is None else approach,
            where.target,
            where.obstacles,
            where.point_cloud,
            where.table,
            where.table_z,
        )
        art = pl.robot.get_name()
        acm = pl.planning_world.get_allowed_collision_matrix()
        pieces: list[tuple[str, np.ndarray]] = []
        cur = q.copy()

        pin = pl.pinocchio_model
        hand_idx = pl.move_group_link_id

        def hand_pose(qq: np.ndarray) -> np.ndarray:
            pin.compute_forward_kinematics(np.concatenate([qq[:7], cur[7:]]))
            return np.asarray(pin.get_link_pose(hand_idx).to_transformation_matrix())

        def hand_error(qq: np.ndarray, T: np.ndarray) -> float:
            return float(np.linalg.norm(hand_pose(qq)[:3, 3] - T[:3, 3]))

        def go(name: str, T: np.ndarray, straight: bool = False, on_line: bool = False) -> str | None:
            """Plan to hand pose T (a screw motion first if ``straight``); ``on_line``: the path must keep to
            the screw path (``straight_tolerance``) or the step fails."""
            nonlocal cur
            r = (
                pl.plan_screw(_pose(T), cur, qpos_step=0.02, time_step=cfg.time_step)
                if straight
                else {"status": "skip"}
            )
            if r["status"] != "Success":
                r = pl.plan_pose(_pose(T), cur, time_step=cfg.time_step, planning_time=cfg.planning_time)
            if r["status"] != "Success":
                return f"{name}: {r['status']}"
            pos = np.asarray(r["position"])
            if hand_error(pos[-1], T) > 1e-3:  # screw motions stop short: finish with an exact IK goal
                fin = pl.plan_pose(
                    _pose(T),
                    np.concatenate([pos[-1], cur[7:]]),
                    time_step=cfg.time_step,
                    planning_time=cfg.planning_time,
                )
                if fin["status"] == "Success":
                    pos = np.concatenate([pos, np.asarray(fin["position"])[1:]])
            if on_line:
                off_m, off_deg = off_screw_path([hand_pose(x) for x in pos], hand_pose(cur[:7]), T)
                if off_m > cfg.straight_tolerance or off_deg > cfg.straight_tolerance_deg:
                    return (
                        f"{name}: no straight path (the hand leaves the line by {100 * off_m:.1f} cm, "
                        f"{off_deg:.0f}°)"
                    )
            pieces.append((name, pos))
            cur = np.concatenate([pos[-1], cur[7:]])
            return None

        pre = grasp.T_world_ee.copy()
        pre[:3, 3] -= cfg.pregrasp_distance * grasp.T_world_ee[:3, 2]  # back along the approach

        def grazes(pos: np.ndarray) -> bool:
            """Whether a waypoint of ``pos`` (n, 7) collides: RRT checks its edges at a resolution coarser
            than a link's few-cm sweep, so a path it returns can pass through a margin between checks."""
            pw = pl.planning_world
            for x in pos:
                pw.set_qpos_all(np.concatenate([x[:7], cur[7:]])[pl.move_group_joint_indices])
                if pw.check_collision():
                    return True
            pw.set_qpos_all(cur[pl.move_group_joint_indices])
            return False

        start = cur.copy()
        err = "no try"
        for _ in range(max(1, cfg.approach_tries) if approach is not None else 1):
            err = go("pre-grasp", pre)
            if err is None and approach is not None and grazes(pieces[-1][1]):
                pieces.pop()
                cur, err = start.copy(), "pre-grasp: the path passes within the approach margin"
            if err is None:
                break
        if approach is not None:  # from here on the tool as it is
            pl.planning_world.remove_object("tool")
            pl.planning_world.add_object(self._fcl_object("tool", tool))
            if err is not None:
                err = go("pre-grasp", pre)
        if err is not None:
            return {"step": "pre-grasp", "reason": err}
        for link in HAND_LINKS:  # the fingers close around the tool
            acm.set_entry("tool", link, True)
        if (err := go("grasp", grasp.T_world_ee, straight=True, on_line=True)) is not None:
            return {"step": "grasp", "reason": err}
        pl.planning_world.set_qpos(art, cur[:7])
        pl.planning_world.attach_object(
            "tool", art, pl.move_group_link_id, _pose(np.linalg.inv(grasp.T_world_ee)), HAND_LINKS
        )
        up = grasp.T_world_ee.copy()
        up[2, 3] += cfg.retreat_height
        if (err := go("retreat", up, straight=True)) is not None:
            return {"step": "retreat", "reason": err}

        def carry(mesh: trimesh.Trimesh) -> None:
            """Attach ``mesh`` as the tool, held as grasped."""
            pw = pl.planning_world
            pw.detach_object("tool", True)
            pw.add_object(self._fcl_object("tool", mesh))
            pw.set_qpos(art, cur[:7])
            pw.attach_object(
                "tool", art, pl.move_group_link_id, _pose(np.linalg.inv(grasp.T_world_ee)), HAND_LINKS
            )

        for k, (name, T) in enumerate(ee):
            if carried is not None and k == 0:  # the transfer to the pre-pose: with a margin
                carry(carried)
            if carried is not None and k == 1:  # contact motions: the tool as it is
                carry(tool)
            if k == 1:  # from the pre-pose on, the tool interacts with the target
                acm.set_entry("tool", "target", True)
            if (err := go(name, T, straight=k > 0, on_line=k > 0)) is not None:
                return {"step": name, "reason": err}
        return _concat(pieces, cfg.time_step)


def grown(mesh: trimesh.Trimesh, margin: float) -> trimesh.Trimesh:
    """``mesh`` with every face about ``margin`` m further out (same faces): each vertex moves along its
    normal far enough that every face around it moves ``margin`` along its own normal (a box corner
    √3·margin, a sphere's vertex margin; at most 3·margin), for clearance in collision checks."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    n = np.asarray(mesh.vertex_normals, dtype=np.float64)
    vf = np.asarray(mesh.vertex_faces)
    fn = np.asarray(mesh.face_normals, dtype=np.float64)
    dots = np.einsum("vkd,vd->vk", fn[np.maximum(vf, 0)], n)
    least = np.where(vf >= 0, dots, np.inf).min(axis=1)
    scale = 1.0 / np.clip(np.where(np.isfinite(least), least, 1.0), 1.0 / 3.0, 1.0)
    return trimesh.Trimesh(v + (margin * scale)[:, None] * n, mesh.faces, process=False)


def off_screw_path(poses: Sequence[np.ndarray], T0: np.ndarray, T1: np.ndarray) -> tuple[float, float]:
    """How far hand ``poses`` (4×4, world) stray from the screw motion T0 → T1 (T0·exp(s·log(T0⁻¹T1)),
    s ∈ [0, 1], the path a straight Cartesian move follows): each pose is matched to the path's nearest
    pose (position distance + 0.1 m per rad of rotation); returns the largest position distance (m) and the
    largest rotation angle (deg) of the poses from their matches."""
    from scipy.linalg import expm, logm

    xi = np.real(logm(np.linalg.inv(T0) @ T1))
    path = np.stack([T0 @ expm(s * xi) for s in np.linspace(0.0, 1.0, 101)])
    A = np.stack([np.asarray(T, dtype=np.float64) for T in poses])
    d = np.linalg.norm(A[:, None, :3, 3] - path[None, :, :3, 3], axis=2)  # (n poses, 101)
    cos = (np.einsum("pij,kij->pk", A[:, :3, :3], path[:, :3, :3]) - 1) / 2  # trace(R_pathᵀ R_pose)
    ang = np.arccos(np.clip(cos, -1.0, 1.0))
    j = np.argmin(d + 0.1 * ang, axis=1)
    rows = np.arange(len(A))
    return float(d[rows, j].max()), float(np.degrees(ang[rows, j].max()))


def _concat(pieces: list[tuple[str, np.ndarray]], dt: float) -> Trajectory:
    rows, segs, n = [], [], 0
    for name, pos in pieces:
        body = pos if not rows else pos[1:]  # each piece starts where the previous ended
        rows.append(body)
        segs.append((name, n, n + len(body)))
        n += len(body)
    P = np.concatenate(rows)
    return Trajectory(ARM_JOINTS, P, np.arange(len(P)) * dt, segs)
