"""Planner settings: key poses (the paper's example values, env prefix ``PLANNER_``), grasp sampling and motion
planning (per-call parameters). Metres, degrees, seconds."""

from __future__ import annotations

from dataclasses import dataclass

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class KeyPoseSettings(BaseSettings):
    """Offsets, distances and angles of the key poses (env prefix ``PLANNER_``)."""

    model_config = SettingsConfigDict(env_prefix="PLANNER_", frozen=True)

    pound_offset: float = Field(0.08, gt=0, description="pre-pound gap between the function regions")
    pound_depth: float = Field(
        0.01, ge=0, le=0.05, description="post-pound: past contact by this much (a strike follows through)"
    )
    cut_offset: float = Field(0.05, gt=0, description="pre-cut gap between the blade and the target")
    cut_depth: float = Field(0.03, gt=0, description="post-cut penetration of the tool into the target")
    cut_span_fraction: float = Field(
        0.7,
        gt=0,
        le=1,
        description="a pitched blade cuts deeper, until the part of it inside the target spans this share of "
        "the shorter of the target's and the blade's horizontal extent along the blade",
    )
    cut_pitches_deg: tuple[float, ...] = Field(
        (0.0, 20.0),
        description="blade pitches tried, handle side up (degrees; later variants): a level spatula blade "
        "puts the hand at the table",
    )
    insert_offset: float = Field(0.06, gt=0, description="pre-insert distance between vector origins")
    insert_distance: float = Field(0.10, gt=0, description="post-insert motion along the insertion vector")
    lift_height: float = Field(0.10, gt=0, description="post-lift motion along +z")
    lift_hand_clearance: float = Field(
        0.01,
        ge=0,
        description="when the tool is held by the part that goes in (a pen's barrel, a stick), the hand and "
        "the fingers closed on it keep this far (m) from the target at the post-insert pose: a lift fails "
        "when a finger touches the target, and a reconstructed handle is a few mm off the real one (a pen "
        "held 5 cm from its inserted end touched a kettle's handle with a finger: lift scene 42; 1.5 cm left "
        "a chopstick only a grasp at its thin end, where one finger pushed it away: lift scene 19)",
    )
    lift_hand_reach: float = Field(
        0.06,
        ge=0,
        description="when the tool is held by the part that goes in, grasps that would be under this far (m) "
        "before the socket centre at the post-insert pose whichever end goes in are ranked after the others: "
        "held mid-way, a 13 cm pen whose end goes 4 cm past a pot's side handle had a finger on the pot with "
        "every grasp (lift scene 2012 of bench/planning.py); a 23 cm chopstick has no such grasp, and its "
        "end grasps on a reconstruction slipped (lift scene 19 of the physics benchmark)",
    )
    sweep_offset: float = Field(0.04, gt=0, description="pre-sweep gap between tool and target")
    table_clearance: float = Field(0.005, ge=0, description="lowest allowed tool point while sweeping")
    sweep_lead_deg: float = Field(
        10.0,
        ge=0,
        le=45,
        description="a side push turns the tool about the vertical by this much, its far end (the function "
        "part's, away from the grasp) forward: a brush's bristles stand 1-2.5 mm inside its ferrule on its "
        "sides, a broom's 5 mm inside its head, and pushed square the ferrule or head carried the target. "
        "The first 24 key-pose variants lead, the next 24 push square (the turn can put a long broom's "
        "pre-pose out of reach)",
    )
    table_z: float = Field(
        0.0,
        ge=-0.5,
        le=0.5,
        description="the table top's height in the base frame, m (the request's robot.table)",
    )
    sweep_distance: float = Field(
        0.15,
        gt=0,
        description="how far the target is pushed along the sweep direction (the tool also closes the "
        "pre-sweep gap)",
    )
    roll_plane_fraction: float = Field(
        0.28,
        gt=0,
        lt=1,
        description="a target rolls when fewer of its upper half's points lie on one plane (2 mm) than this "
        "share (measured on the classical reconstruction: balls 0.16-0.23, blocks and sponges 0.32-0.63)",
    )
    roll_push_speed: float = Field(
        0.03,
        gt=0,
        description="top speed of the tool (m/s) pushing a target that rolls: it rolls on after the push at "
        "about the speed it was pushed with",
    )
    roll_coast: float = Field(
        0.01,
        ge=0,
        description="how far a target that rolls runs on after a push at roll_push_speed (m), taken off the "
        "push: 0-3.4 cm for the scene kit's balls in SAPIEN",
    )
    pour_height: float = Field(0.15, gt=0, description="most pour point height above the rim (m)")
    pour_min_height: float = Field(0.05, gt=0, description="least pour point height above the rim (m)")
    pour_height_radii: float = Field(
        1.5,
        gt=0,
        description="pour point height above the rim in the rim's radii, within [pour_min_height, "
        "pour_height]: a stream falling 15 cm spreads and bounces out of a mug 9 cm across",
    )
    pour_lateral: float = Field(
        0.5, ge=0, le=1, description="pour point distance from the rim centre / radius"
    )
    pre_pour_tilt_deg: float = Field(30.0, ge=0, le=90)
    post_pour_tilt_deg: float = Field(90.0, ge=0, le=135)
    pour_empty_tilt_deg: float = Field(
        125.0,
        ge=0,
        le=180,
        description="least turn (deg) of the vessel's opening from world up at the post-pour pose (a vessel "
        "stands opening up when it is grasped). A pour direction near horizontal (a pan's, a scoop's: from "
        "the centroid to the far rim) tilted to straight down stands the vessel on its edge: a pan's wall "
        "kept the content in at 90°, a scoop's (a 3 cm deep cup with a side handle) at 100°",
    )
    pre_pour_max_turn_deg: float = Field(
        60.0,
        ge=0,
        le=180,
        description="most turn (deg) of the vessel's opening from world up at the pre-pour pose, where the "
        "content is placed: a pour direction along the vessel's axis (a cup's, a bottle's) tilted below "
        "horizontal turns it upside down before the pour starts, and a cup placed horizontal spilled its "
        "content beside a bowl on the way to the post-pour pose",
    )
    pour_max_turn_deg: float = Field(
        180.0,
        ge=0,
        le=180,
        description="most turn (deg) of the vessel's opening from world up at the post-pour pose (key-pose "
        "variants 0-7 and 16-23, …): a bottle empties through its neck only turned upside down",
    )
    pour_reach_turn_deg: float = Field(
        135.0,
        ge=0,
        le=180,
        description="most turn (deg) of the opening at the post-pour pose in key-pose variants 8-15, 24-31, …: "
        "a cup held by its sleeve and turned upside down over a small target puts the wrist on the target; "
        "turned 135° it empties all the same",
    )
    pour_narrow_neck: float = Field(
        0.72,
        ge=0,
        description="a vessel whose opening's radius is under this share of its body's (skills.pour.neck_ratio: "
        "a bottle 0.52 on the scene kit's meshes, 0.61-0.63 reconstructed; a mug 0.80 and 0.93, a cup 1.2 and "
        "1.3) has no reach-turn variants: turned 135° a bottle kept 8 of 20 spheres in its shoulder (pour "
        "scene 13 of the physics benchmark)",
    )
    pour_max_cover: float = Field(
        0.1,
        ge=0,
        le=1,
        description="share of the vessel's opening the hand may lie over (within pour_cover_height above "
        "it) before a grasp is tried after those that leave it clear: a palm over a mug's mouth is a lid "
        "once the mug is tipped",
    )
    pour_cover_height: float = Field(0.15, gt=0, description="how far above the opening a hand covers it (m)")
    pour_tip_fraction: float = Field(
        0.25, gt=0, le=1, description="share of the function region that is the spout"
    )


@dataclass(frozen=True)
class GraspSettings:
    n_points: int = 400
    approach_samples: int = 12
    friction_deg: float = 20.0
    clearance: float = 0.004  # extra opening on each side
    # Tried first when above ``clearance``: a wider opening on each side where the open fingers still clear
    # the tool, the scene and the table, so a tool off its modelled pose by up to this much is still closed
    # on. 0 for exact geometry (ground-truth meshes); the service's planner stages, which plan on
    # reconstructions, use RECONSTRUCTED_GRASPS (a finger 4 mm beside a reconstructed 8 mm chopstick came
    # down on top of the real one).
    wide_clearance: float = 0.0
    min_width: float = 0.002
    max_candidates: int = 20
    seed: int = 0
    # Where the contact line may sit along the hand's z (m from panda_hand): the pads span 0.0946–0.1121;
    # 0.105 is their centre, deeper values hold a part lying flat by the fingertips.
    contact_depths: tuple[float, ...] = (0.105, 0.108, 0.1105)
    # A grasp whose hand or fingers come this close to an observed point of another object is ranked last:
    # the motion planner sees those points as 1 cm voxels (up to 1.7 cm from the point).
    cloud_clearance: float = 0.015
    # A grasp contact this far (m) from every observed point of the tool lies on surface the reconstruction
    # guessed; such grasps are ranked after those with both contacts seen (when the sampler is given them).
    unseen_contact: float = 0.015


RECONSTRUCTED_GRASPS = GraspSettings(wide_clearance=0.012)


@dataclass(frozen=True)
class MotionSettings:
    planning_time: float = 1.5  # s per RRT-Connect query
    time_step: float = 0.05  # s between trajectory samples
    pregrasp_distance: float = 0.08
    retreat_height: float = 0.08
    # The grasp approach and every contact motion (pre-X → post-X) must keep the hand on the screw path
    # between its end poses: a fallback RRT path that wanders would close the fingers through the tool or
    # strike, cut or push somewhere else than the key poses say. (The retreat, a lift into free space, may.)
    straight_tolerance: float = 0.02  # m, hand position off the screw path
    straight_tolerance_deg: float = 10.0  # hand orientation off the screw path
    timeout: float = 60.0
    max_attempts: int = 40  # pairs motion-planned (RRT); pairs the cheap screen rejects do not count
    variants: int = 48  # key-pose variants per grasp in the pair grid (repeats are skipped)
    seed: int = 0  # mplib / OMPL global seed: the same request plans the same trajectory
    # On the way from the retreat to the pre-pose the carried tool is planned grown by this much (m): RRT
    # paths graze what they avoid (measured 0.6 mm from a bowl), and a reconstructed tool or target is a
    # few mm off the real one (a pipeline pour knocked its bowl 9 cm on the way to the pre-pour pose).
    # Under the 5 mm a sweep keeps off the table at its pre-pose; a pre-pose nearer something than that is
    # planned to with the tool as it is. 0: the mesh as it is.
    tool_margin: float = 0.004
    # On the way from the start to the pre-grasp the arm keeps this far (m) from the tool it is about to
    # grasp: a reconstruction's unseen back is up to ~1 cm inside the real one (pour scene 11's bottle),
    # and an arm planned past it with no margin knocked the real bottle over before the fingers closed. A
    # pre-grasp not reachable so is planned to with the tool as it is; the grasp's straight approach
    # always sees the tool as it is. 0: no margin.
    approach_margin: float = 0.015
    approach_tries: int = 3  # RRT paths to the pre-grasp tried with the margin before planning without it
    # A pair whose planned trajectory the independent re-check rejects is planned again with another seed
    # this many times before the next pair: the time parameterisation smooths RRT's checked polyline into a
    # spline that can cut a corner through something (cut scene 16 of bench/planning.py: the only pair that
    # passed the screen grazed the dough on the way to the pre-cut pose).
    recheck_replans: int = 2


class FeasibilitySettings(BaseSettings):
    """The closed loop's check of a chosen tool before planning (env prefix ``FEASIBILITY_``). Lengths in m.

    The function-part geometry each task needs, measured on the reconstructed mesh's region: a cutting
    part is thin, a lifting part thin enough to go under a handle, a sweeping part broad, a pounding part
    solid, a pouring part hollow (share of its surface facing its own inside)."""

    model_config = SettingsConfigDict(env_prefix="FEASIBILITY_", frozen=True)

    # 15 mm, not a blade's true 2-4 mm: the classical reconstruction extrudes a knife's or a cleaver's
    # blade, held off the table by its handle, down to the table (measured 12 and 13 mm on cut scenes 13
    # and 11); a mug's rim measures 16 mm, a block 47 mm.
    cut_max_thickness: float = Field(0.015, gt=0, description="thinnest extent of a cutting part")
    lift_max_thickness: float = Field(0.02, gt=0, description="thinnest extent of a lifting part")
    sweep_min_width: float = Field(0.02, gt=0, description="middle extent of a sweeping part")
    pound_min_thickness: float = Field(0.006, gt=0, description="thinnest extent of a pounding part")
    pour_min_concave: float = Field(
        0.0,
        ge=0,
        le=1,
        description="share of a pouring part's surface that faces its own inside. Off by default: meshes "
        "reconstructed from outside (SAM 3D, the embedded reconstructor) have no inner walls, so a "
        "container measured 1 %–11 % and a hook 49 %; set it where meshes have inner surfaces",
    )
    reach_pairs: int = Field(
        200,
        ge=1,
        description="(grasp, key-pose variant) pairs IK-screened for reach (about 35 ms each); the planner "
        "screens every pair within its timeout: with 40 the cleaver of cut scene 3, reachable at its "
        "197th screened pair, was rejected and a ladle chosen",
    )
