"""Skin-colour front-end: segmentation, labels kept through crossings, rays, adaptation, no false faces."""

import numpy as np
from test_frontends_scenes import (
    FACE,
    L_HAND,
    R_HAND,
    SKIN_RGB,
    Sphere,
    make_frame,
    person_points,
    room,
)

from voodoo_cli.frontends.config import FrontendConfig, SkinConfig
from voodoo_cli.frontends.inputs import FrontEnds, parse_inputs
from voodoo_cli.frontends.skin import (
    MODEL_POINT,
    Blob,
    Prediction,
    SkinModel,
    assign_labels,
    _depth_edges,
    chromaticity,
    depth_edges_reference,
    find_blobs,
    SkinFeature,
    SkinObservation,
    layout_labels,
    limb_points,
    skin_mask,
    skin_pixels,
)
from voodoo_cli.tracker.measurements import FACE_POINT, HAND_POINTS

CODES = {"face": FACE, "l_hand": L_HAND, "r_hand": R_HAND}


def _blob(u, v, area, component):
    """A square blob of ``area`` pixels centred at (u, v)."""
    side = int(np.sqrt(area))
    return Blob(np.array([u, v]), area, component, (int(u) - side // 2, int(v) - side // 2, side, side))


def _iou(a, b):
    return (a & b).sum() / max((a | b).sum(), 1)


def _pixels(*rgb):
    return np.array(rgb, dtype=np.uint8).reshape(1, -1, 3)


def test_skin_model_accepts_skin_and_rejects_other_colours():
    config = SkinConfig(open_px=1)
    model = SkinModel.prior(config)
    # skin in three brightnesses; grey, blue-grey, green shirt, saturated red; skin hue too dark
    mask = skin_mask(_pixels(SKIN_RGB, (150, 101, 75), (240, 162, 120), (128, 128, 128), (90, 110, 150),
                             (40, 90, 60), (220, 40, 40), (15, 10, 8)), model, config)
    assert mask.tolist() == [[True, True, True, False, False, False, False, False]]


def test_prior_spans_light_to_dark_skin_but_not_grey():
    config = SkinConfig(open_px=1)
    tones = [(237, 199, 173), (217, 166, 133), (184, 133, 97), (140, 94, 64), (92, 59, 38)]
    greys = [(60, 60, 60), (128, 128, 128), (230, 230, 230), (120, 125, 130), (135, 128, 120)]
    mask = skin_mask(_pixels(*tones, *greys), SkinModel.prior(config), config)
    assert mask.tolist() == [[True] * 5 + [False] * 5]


def test_segmentation_finds_face_and_hands():
    frame, truth = make_frame(room(), tof=False)
    mask = skin_mask(frame.left.rgb, SkinModel.prior(SkinConfig()), SkinConfig())
    skin_truth = np.isin(truth["left_labels"], [FACE, L_HAND, R_HAND])
    assert _iou(mask, skin_truth) > 0.9
    _, blobs = find_blobs(mask, SkinConfig())
    assert len(blobs) == 3


def _label_of(feature, labels):
    """The rendered label most of a labelled region's pixels carry."""
    values = labels[feature.pixels[:, 0], feature.pixels[:, 1]]
    return np.bincount(values, minlength=5).argmax()


def _run(positions, *, predicted=True, config=None):
    """Track face and hands through frames; the previous posture is the previous true position.

    Returns, per frame, {label: rendered code under the blob} for every labelled blob, and the
    measurements.
    """
    fe = FrontEnds(config or FrontendConfig(), parse_inputs("2d"))
    previous = None
    out = []
    for i, pose in enumerate(positions):
        frame, truth = make_frame(room(**pose), tof=False, index=i)
        m = fe.measure(frame, previous if predicted else None)
        obs = fe.last_skin
        out.append(({label: _label_of(f, truth["left_labels"]) for label, f in obs.features.items()}, m, obs))
        previous = person_points(**pose)
    return out


def test_labels_follow_hands_that_cross_and_rise_above_the_head():
    # the left hand sweeps right to left across the body and up over the head; the right hand
    # goes the other way, low: sizes and the image layout would swap the labels, the projected
    # posture does not
    t = np.linspace(0, 1, 9)
    positions = [dict(l_hand=(0.35 - 0.7 * s, 1.0 + 0.9 * s), r_hand=(-0.35 + 0.7 * s, 1.0)) for s in t]
    results = _run(positions)
    total = wrong_shared = 0
    for labels, _, obs in results:
        for label, code in labels.items():
            total += 1
            shared = sum(f.blob is obs.features[label].blob for f in obs.features.values()) > 1
            if code != CODES[label]:
                # only a hand passing in front of the face, sharing its blob, may be off, and
                # then it weighs at most half
                assert shared and obs.features[label].confidence <= 0.5, (label, code)
                wrong_shared += 1
    assert total >= 3 * len(positions) - 1  # the hand passing the face may be left out once
    assert wrong_shared <= 1


def test_clapping_hands_share_their_merged_blob():
    # in front of the chest, touching at 4 cm from the middle (hand spheres of 5.5 cm radius)
    gaps = (0.2, 0.1, 0.05, 0.04, 0.1, 0.2)
    positions = [dict(l_hand=(g, 1.2), r_hand=(-g, 1.2), hand_y=-0.35) for g in gaps]
    results = _run(positions)
    for labels, m, obs in results:
        assert set(labels) == {"face", "l_hand", "r_hand"}
        assert labels["face"] == FACE
        assert labels["l_hand"] == L_HAND and labels["r_hand"] == R_HAND  # each its own half
    touching = results[3][2].features
    assert touching["l_hand"].blob is touching["r_hand"].blob  # one blob for both hands
    assert touching["l_hand"].confidence < 0.6  # a shared blob weighs less
    apart = results[0][0]
    assert apart["l_hand"] == L_HAND and apart["r_hand"] == R_HAND


def test_a_hand_whose_blob_vanished_does_not_share_the_other_hands_blob():
    # the left hand is seen on its own, then its skin is lost (a glove of shadow, too small to
    # find far away) while the posture's left hand drifted onto the right hand: the two
    # predictions coincide as in a clap, but the left hand's own region was last seen 0.5 m away
    pose = dict(l_hand=(0.25, 1.0), r_hand=(-0.25, 1.0))
    frame, _ = make_frame(room(**pose), tof=False, index=0)
    fe = FrontEnds(FrontendConfig(), parse_inputs("2d"))
    fe.measure(frame, person_points(**pose))
    assert set(fe.last_skin.features) == {"face", "l_hand", "r_hand"}
    hidden = [Sphere(s.centre, s.radius, (60, 60, 60), s.label) if getattr(s, "label", None) == L_HAND else s
              for s in room(**pose)]
    drifted = person_points(**pose)
    drifted[HAND_POINTS["l"]] = drifted[HAND_POINTS["r"]] + np.array([0.03, 0.0, 0.0])
    for i in (1, 2, 3):
        frame, truth = make_frame(hidden, tof=False, index=i)
        (lines,) = fe.measure(frame, drifted).line_relations
        assert HAND_POINTS["l"] not in lines.model_points
        assert _label_of(fe.last_skin.features["r_hand"], truth["left_labels"]) == R_HAND
    # hands that come together do share: the left hand's own region was last seen next to the blob
    fresh = FrontEnds(FrontendConfig(), parse_inputs("2d"))
    near = dict(l_hand=(0.0, 1.2), r_hand=(-0.11, 1.2), hand_y=-0.35)
    frame, _ = make_frame(room(**near), tof=False, index=0)
    fresh.measure(frame, person_points(**near))
    assert {"l_hand", "r_hand"} <= set(fresh.last_skin.features)
    frame, _ = make_frame(hidden_left(room(**near)), tof=False, index=1)
    together = person_points(**near)
    together[HAND_POINTS["l"]] = together[HAND_POINTS["r"]] + np.array([0.03, 0.0, 0.0])
    (lines,) = fresh.measure(frame, together).line_relations
    assert HAND_POINTS["l"] in lines.model_points


def hidden_left(scene):
    return [Sphere(s.centre, s.radius, (60, 60, 60), s.label) if getattr(s, "label", None) == L_HAND else s
            for s in scene]


def test_rays_pass_through_the_face_and_hand_centres():
    pose = dict(face=(0.1, 1.55), l_hand=(0.4, 1.3), r_hand=(-0.3, 0.9))
    frame, _ = make_frame(room(**pose), tof=False)
    fe = FrontEnds(FrontendConfig(), parse_inputs("2d"))
    m = fe.measure(frame, person_points(**pose))
    (lines,) = m.line_relations
    truth = person_points(**pose)
    for name, o, d, w in zip(lines.model_points, lines.origins, lines.directions, lines.weights):
        centre = truth[name]
        distance = np.linalg.norm(np.cross(centre - o, d))
        # the blob centre is that of the visible sphere cap: within a centimetre of the centre
        assert distance < 0.01, name
        assert w > (25 if name == FACE_POINT else 15)
    assert set(lines.model_points) == {FACE_POINT, *HAND_POINTS.values()}


def test_stereo_points_of_the_blobs_become_limb_points():
    pose = dict(face=(0.0, 1.6), l_hand=(0.3, 1.1), r_hand=(-0.3, 1.1))
    frame, _ = make_frame(room(**pose), tof=False)
    m = FrontEnds(FrontendConfig(), parse_inputs("skin3d")).measure(frame, person_points(**pose))
    assert not m.line_relations and not m.free
    by_limb = {lp.limb: lp for lp in m.limb}
    assert set(by_limb) == {"head", "l_lower_arm", "r_lower_arm"}
    truth = person_points(**pose)
    for limb, name, radius in (("head", FACE_POINT, 0.09), ("l_lower_arm", HAND_POINTS["l"], 0.055),
                               ("r_lower_arm", HAND_POINTS["r"], 0.055)):
        surface = np.abs(np.linalg.norm(by_limb[limb].points - truth[name], axis=1) - radius)
        # a quarter pixel of disparity is 5 cm at 2.35 m; the points stay off the wall at 5 m
        assert len(surface) > 20 and np.median(surface) < 0.05 and surface.max() < 0.15, limb


def test_frames_without_skin_or_light_give_no_relations():
    fe = FrontEnds(FrontendConfig(), parse_inputs("fused"))
    frame, _ = make_frame(room(), tof=False)
    no_skin = [item for item in room() if not (isinstance(item, Sphere) and item.colour == SKIN_RGB)]
    empty, _ = make_frame(no_skin, tof=False)
    dark = make_frame(room(), tof=False)[0]
    dark.left.rgb = (dark.left.rgb // 12).astype(np.uint8)
    dark.right.rgb = (dark.right.rgb // 12).astype(np.uint8)
    black = make_frame(room(), tof=False)[0]
    black.left.rgb = np.zeros_like(black.left.rgb)
    black.right.rgb = np.zeros_like(black.right.rgb)
    for f in (empty, dark, black):
        m = fe.measure(f, person_points())
        assert not m.line_relations and not m.limb


def test_a_second_persons_face_is_not_taken_for_the_tracked_one():
    bystander = Sphere((-0.9, 3.2, 1.65), 0.09, SKIN_RGB, 0)
    frame, truth = make_frame(room() + [bystander], tof=False)
    fe = FrontEnds(FrontendConfig(), parse_inputs("2d"))
    (lines,) = fe.measure(frame, person_points()).line_relations
    assert lines.model_points.count(FACE_POINT) == 1
    face_ray = lines.directions[lines.model_points.index(FACE_POINT)]
    true_face = person_points()[FACE_POINT]
    assert np.linalg.norm(np.cross(true_face - lines.origins[0], face_ray)) < 0.02
    # without a posture to go by, labels are guesses: at most one face, and a low weight
    fresh = FrontEnds(FrontendConfig(), parse_inputs("2d"))
    (guess,) = fresh.measure(frame).line_relations
    assert guess.model_points.count(FACE_POINT) == 1
    assert guess.weights.max() <= 0.3 * 30.0 + 1e-9


def test_the_face_alone_in_view_is_no_hand():
    # a bystander's face close to where a hand is predicted, but of a face's size at that depth
    blobs = [_blob(100.0, 60.0, 900, 1), _blob(160.0, 150.0, 150, 2)]
    predictions = {"face": Prediction(np.array([102.0, 62.0]), 50.0, 800.0),
                   "l_hand": Prediction(np.array([170.0, 70.0]), 40.0, 150.0),
                   "r_hand": Prediction(np.array([150.0, 148.0]), 40.0, 150.0)}
    labelled = assign_labels(blobs, predictions, SkinConfig())
    assert labelled["face"].blob.component == 1 and labelled["r_hand"].blob.component == 2
    assert "l_hand" not in labelled  # the face blob is too big for a hand and already taken


def test_hungarian_matching_beats_greedy_nearest():
    # blob A is nearest to both predictions; the right answer sends l_hand to B
    a, b = _blob(100.0, 100.0, 150, 1), _blob(100.0, 130.0, 150, 2)
    predictions = {"l_hand": Prediction(np.array([100.0, 108.0]), 40.0, 150.0),
                   "r_hand": Prediction(np.array([100.0, 95.0]), 40.0, 150.0)}
    labelled = assign_labels([a, b], predictions, SkinConfig())
    assert labelled["r_hand"].blob is a and labelled["l_hand"].blob is b


def test_layout_guess_puts_the_persons_right_hand_on_the_image_left():
    face, left_img, right_img = (_blob(160.0, 60.0, 900, 1), _blob(100.0, 150.0, 150, 2),
                                 _blob(220.0, 150.0, 150, 3))
    labelled = layout_labels([face, left_img, right_img], np.diag([300.0, 300.0, 1.0]), SkinConfig())
    assert labelled["face"].blob is face
    assert labelled["r_hand"].blob is left_img and labelled["l_hand"].blob is right_img


def test_model_adapts_to_the_persons_skin_and_returns_from_drift():
    config = SkinConfig()
    prior = SkinModel.prior(config)
    person = np.array([0.49, 0.30])
    rng = np.random.default_rng(0)
    model = prior
    for _ in range(40):
        model = model.adapted(person + rng.normal(0, 0.01, (500, 2)), prior, config)
    assert np.linalg.norm(model.mean - person) < 0.005
    # following a far-off colour (a wooden door the blobs slid onto) ends back at the prior
    for _ in range(60):
        model = model.adapted(np.array([0.60, 0.33]) + rng.normal(0, 0.01, (500, 2)), prior, config)
    assert np.linalg.norm(model.mean - prior.mean) < 0.05
    std = np.sqrt(np.diag(model.cov))
    assert np.all(std >= 0.5 * np.sqrt(np.diag(prior.cov)) - 1e-12)


def test_tracker_adapts_its_model_on_a_person_with_other_skin():
    darker = (170, 105, 70)  # r = 0.49, g = 0.30
    scene = [Sphere(s.centre, s.radius, darker, s.label)
             if isinstance(s, Sphere) and s.colour == SKIN_RGB else s
             for s in room()]
    frame, truth = make_frame(scene, tof=False)
    fe = FrontEnds(FrontendConfig(), parse_inputs("2d"))
    for _ in range(15):
        fe.measure(frame, person_points())
    rg, _ = chromaticity(np.array([[darker]], dtype=np.uint8))
    prior_off = np.linalg.norm(SkinModel.prior(SkinConfig()).mean - rg[0, 0])
    assert np.linalg.norm(fe.skin_tracker.model.mean - rg[0, 0]) < prior_off / 2
    skin_truth = np.isin(truth["left_labels"], [FACE, L_HAND, R_HAND])
    assert _iou(fe.last_skin.mask, skin_truth) > 0.9


def test_model_point_names_are_the_measurement_contract():
    assert MODEL_POINT == {"face": FACE_POINT, "l_hand": HAND_POINTS["l"], "r_hand": HAND_POINTS["r"]}


def test_an_edge_on_hand_two_pixels_wide_survives_the_opening():
    config = SkinConfig()
    rgb = np.full((40, 40, 3), (90, 110, 150), dtype=np.uint8)
    rgb[5:20, 10:12] = SKIN_RGB  # a hand seen edge-on: 2 x 15 pixels
    rgb[5:35, 30] = SKIN_RGB  # a one-pixel line of skin colour along an edge: noise
    rgb[25:27, 5:7] = SKIN_RGB  # a speck
    mask = skin_mask(rgb, SkinModel.prior(config), config)
    assert mask[5:20, 10:12].all()
    assert not mask[:, 30].any() and not mask[25:27, 5:7].any()


def test_a_label_the_posture_lost_follows_its_own_last_blob():
    pose = dict(l_hand=(0.3, 1.0), r_hand=(-0.3, 1.0))
    frame, truth = make_frame(room(**pose), tof=False)
    fe = FrontEnds(FrontendConfig(), parse_inputs("2d"))
    fe.measure(frame, person_points(**pose))
    # the posture's left hand jumps far off (a lost forearm); the skin tracker keeps it
    lost = person_points(**pose)
    lost[HAND_POINTS["l"]] = lost[HAND_POINTS["l"]] + np.array([0.0, 0.0, 0.8])
    (lines,) = fe.measure(frame, lost).line_relations
    weights = dict(zip(lines.model_points, lines.weights))
    assert _label_of(fe.last_skin.features["l_hand"], truth["left_labels"]) == L_HAND
    assert weights[HAND_POINTS["l"]] <= 0.4 * 20.0 + 1e-9 and weights[HAND_POINTS["r"]] > 15


def test_stereo_depth_cuts_a_hand_free_of_the_skin_coloured_box_behind_it():
    mask = np.zeros((60, 80), dtype=bool)
    mask[10:50, 30:70] = True  # a box, 4.2 m away
    mask[20:30, 20:34] = True  # a hand overlapping its left edge, 2.4 m away
    depth = np.full(mask.shape, 4.2)
    depth[20:30, 20:34] = 2.4
    k = np.diag([300.0, 300.0, 1.0])
    _, merged = find_blobs(mask, SkinConfig())
    assert len(merged) == 1
    _, cut = find_blobs(mask, SkinConfig(), depth, k)
    near = [b for b in cut if abs(b.depth_m - 2.4) < 0.01]
    far = [b for b in cut if abs(b.depth_m - 4.2) < 0.01]
    assert len(near) == 1 and len(far) == 1
    # the hand keeps what lies clear of the step: 10 x 14 pixels less the cut column and its rim
    assert 0.6 * 140 <= near[0].area <= 140 and np.allclose(near[0].centre, [26, 24.5], atol=1.5)


def test_hands_that_met_part_each_on_its_own_forearms_side():
    # after a clap both hands' own predictions coincide; the elbows are apart: each blob goes to
    # the hand whose elbow it is next to, whichever way the elbows lie
    a, b = _blob(90.0, 120.0, 150, 1), _blob(130.0, 120.0, 150, 2)
    here = np.array([110.0, 118.0])
    for left_elbow, right_elbow, left_blob in (((150.0, 140.0), (70.0, 140.0), b),
                                               ((70.0, 140.0), (150.0, 140.0), a)):
        predictions = {"l_hand": Prediction(here, 40.0, 150.0, root=np.array(left_elbow)),
                       "r_hand": Prediction(here + [0.5, 0.0], 40.0, 150.0, root=np.array(right_elbow))}
        labelled = assign_labels([a, b], predictions, SkinConfig())
        assert labelled["l_hand"].blob is left_blob
        assert {labelled["l_hand"].blob.component, labelled["r_hand"].blob.component} == {1, 2}
    # the elbows do not outweigh the hands' own predictions where those tell the hands apart
    predictions = {"l_hand": Prediction(np.array([90.0, 120.0]), 40.0, 150.0, root=np.array([150.0, 140.0])),
                   "r_hand": Prediction(np.array([130.0, 120.0]), 40.0, 150.0, root=np.array([70.0, 140.0]))}
    labelled = assign_labels([a, b], predictions, SkinConfig())
    assert labelled["l_hand"].blob is a and labelled["r_hand"].blob is b


def test_a_guessed_face_is_one_the_3d_data_can_check_and_that_moved():
    k = np.diag([300.0, 300.0, 1.0])
    config = SkinConfig()

    def blob(u, v, area, component, depth=float("nan"), share=float("nan")):
        side = int(np.sqrt(area))
        z2 = depth * depth
        return Blob(np.array([u, v]), area, component, (int(u) - side // 2, int(v) - side // 2, side, side),
                    depth, area * z2 / (300.0 * 300.0), share)

    # a skin-coloured patch at the image border, out of every 3D sensor's view, with skin-coloured
    # furniture below it (hand-like), against the person's face at 2.5 m
    border = blob(10.0, 100.0, 400, 1)
    furniture = [blob(40.0, 160.0, 60, 2), blob(60.0, 170.0, 60, 3)]
    face = blob(160.0, 60.0, 360, 4, depth=2.5, share=0.0)
    labelled = layout_labels([border, *furniture, face], k, config)
    assert labelled["face"].blob is face
    # two faces the data can check: the one on the static background (a poster) ranks below
    poster = blob(60.0, 60.0, 360, 5, depth=2.5, share=1.0)
    assert layout_labels([poster, face], k, config)["face"].blob is face
    # but a person who stood still all session is background too: still a face
    assert layout_labels([poster], k, config)["face"].blob is poster
    # with no depth anywhere (2D only), the image layout alone decides, as before
    assert layout_labels([border, *furniture], k, config)["face"].blob is border


def test_where_3d_data_find_the_person_guessed_labels_are_no_measurement():
    # the same frame with stereo: before any posture (the tracker has not started) no skin
    # relation is given, the start comes from the 3D data; with a posture the labels follow it
    frame, _ = make_frame(room(), tof=False)
    fe = FrontEnds(FrontendConfig(), parse_inputs("fused"))
    first = fe.measure(frame)
    assert not first.line_relations and not first.limb and first.free
    followed = fe.measure(frame, person_points())
    (lines,) = followed.line_relations
    assert set(lines.model_points) == {FACE_POINT, *HAND_POINTS.values()} and followed.limb


def test_skin_pixels_are_the_chromaticity_test_to_the_bit():
    # the one-pass kernel against the whole-image numpy reference, on any colours and models
    config = SkinConfig()
    rng = np.random.default_rng(5)
    for trial in range(8):
        model = SkinModel.prior(config)
        model.mean = model.mean + rng.normal(0.0, 0.02, 2)
        model.cov = model.cov * rng.uniform(0.5, 3.0)
        rgb = rng.integers(0, 256, (60, 80, 3), dtype=np.uint8)
        r, g = model.mean
        tones = rng.uniform(60.0, 240.0, (10, 80, 1)) * [r, g, 1.0 - r - g] * 3  # the model's own colour
        rgb[:10] = np.clip(tones + rng.normal(0.0, 2.0, tones.shape), 0, 255).astype(np.uint8)
        rgb[10:15] = rng.integers(0, 20, (5, 80, 3))  # near the intensity limit
        rg, intensity = chromaticity(rgb)
        expected = (model.mahalanobis_sq(rg) <= config.threshold_sigma**2) & (intensity >= config.min_intensity)
        got = skin_pixels(rgb, model, config)
        assert got.dtype == bool and got.shape == (60, 80)
        np.testing.assert_array_equal(got, expected)
        assert expected[:10].any()


def test_depth_edges_are_the_numpy_reference_to_the_bit():
    # steps on both sides of the gate, NaN neighbours, float64 (stereo) and float32 (ToF) images
    rng = np.random.default_rng(9)
    for dtype in (np.float64, np.float32):
        depth = (2.0 + np.cumsum(rng.choice([0.0, 0.5, -0.5, 0.49999, 0.50001, 0.3], (40, 50)), axis=1)
                 + rng.normal(0.0, 0.01, (40, 50))).astype(dtype)
        depth[rng.random(depth.shape) < 0.15] = np.nan
        for step in (0.5, 0.1, 0.333):
            expected = depth_edges_reference(depth, step)
            assert expected.any() and not expected.all()
            np.testing.assert_array_equal(_depth_edges(depth, step), expected)


def test_the_mask_skips_the_restore_only_where_nothing_can_be_restored():
    # a mask of speckle (little lost to the opening) and one with an edge-on hand (a whole region
    # lost): both equal to the full computation with the restore
    config = SkinConfig()
    rgb = np.zeros((60, 80, 3), dtype=np.uint8)
    rgb[10:30, 10:30] = SKIN_RGB
    speckle = rgb.copy()
    speckle[40, 40] = speckle[45, 60] = SKIN_RGB
    edge_on = rgb.copy()
    edge_on[35:55, 50:52] = SKIN_RGB
    model = SkinModel.prior(config)
    for image, restored in ((speckle, False), (edge_on, True)):
        mask = skin_mask(image, model, config)
        assert mask[12:28, 12:28].all() and not mask[40, 40] and not mask[45, 60]
        assert mask[35:55, 50:52].all() == restored


def test_limb_points_erode_each_region_as_the_whole_image_would():
    # regions in the middle, on the image's edges and corner: their eroded points equal those
    # of the erosion of a whole-image mask
    import cv2

    from voodoo_cli.frontends.stereo import StereoView

    config = SkinConfig()
    rng = np.random.default_rng(2)
    height, width = 60, 80
    index = np.flatnonzero(rng.random(height * width) < 0.7)
    view = StereoView(np.zeros((height, width, 3), np.uint8), np.zeros((height, width), np.float32),
                      np.zeros((height, width)), rng.normal(0.0, 0.01, (len(index), 3)) + [1.0, 0.0, 2.0], index)
    regions = {"face": (slice(20, 35), slice(30, 50)), "l_hand": (slice(0, 12), slice(70, 80)),
               "r_hand": (slice(50, 60), slice(0, 9))}
    features = {}
    for label, window in regions.items():
        mask = np.zeros((height, width), dtype=bool)
        mask[window] = True
        mask[window[0].start + 4, window[1].start + 3] = False  # a hole
        pixels = np.argwhere(mask)
        blob = Blob(pixels.mean(axis=0)[::-1], len(pixels), 1, (0, 0, 1, 1))
        features[label] = SkinFeature(label, blob, 1.0, pixels, pixels.mean(axis=0)[::-1])
    observation = SkinObservation(features, np.zeros((height, width), np.int32), np.zeros((height, width), bool))
    got = {item.limb: item.points for item in limb_points(observation, view, config)}
    size = 2 * config.erode_px + 1
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    for label, item in features.items():
        whole = np.zeros((height, width), np.uint8)
        whole[item.pixels[:, 0], item.pixels[:, 1]] = 1
        points = view.points_in(cv2.erode(whole, kernel).astype(bool))
        median = np.median(points, axis=0)
        expected = points[np.linalg.norm(points - median, axis=1) <= config.max_point_spread_m]
        assert len(expected) > 10
        np.testing.assert_array_equal(got[{"face": "head", "l_hand": "l_lower_arm",
                                           "r_hand": "r_lower_arm"}[label]], expected)
