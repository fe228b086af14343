"""Events: each synthetic scenario produces its own event and no other."""
from collections import Counter, deque

import numpy as np
import pytest
from syba_ros.bench.monitor import synthetic
from syba_ros.core.contact import ContactTimes, UNKNOWN_CONTACT
from syba_ros.core.events import (EventClassifier, EventConfig, lateral_offset, time_to_contact,
                                  vectors_allow_contact, vectors_reach_contact, window_frames)
from syba_ros.core.tracking import Track, Tracker
from syba_ros.sim.scene import SCENARIOS, Scene

VEHICLE_EVENTS = [e for e in SCENARIOS if e != 'empty']
PERIOD_S = 0.04  # 25 fps, as the synthetic scenes


def level_of(classifier, event, ttc_s, contact_s, vectors_read=True):
    """Return track 1's level with vectors that put contact in contact_s (nan: cannot say)."""
    return classifier.level(1, event, ttc_s, PERIOD_S, ContactTimes(contact_s, contact_s),
                            vectors_read)


def events_on_truth(event):
    """Events of the tracks fed with the scenario's exact boxes (isolates the rules)."""
    scene = Scene(event, frames=40)
    tracker, classifier, votes = Tracker(), EventClassifier(), Counter()
    for index in range(scene.frames):
        _, boxes = scene.render(index)
        tracker.update([(x0, y0, x1 - x0, y1 - y0) for _, _, (x0, y0, x1, y1) in boxes],
                       period_s=0.04)
        for track in tracker.confirmed():
            votes[classifier.classify(track, scene.size, 1.0 / scene.fps)] += 1
    return votes


@pytest.mark.parametrize('event', VEHICLE_EVENTS)
@pytest.mark.slow
def test_rules_give_the_scenario_event_only(event):
    votes = events_on_truth(event)
    assert set(votes) == {event}, votes


@pytest.mark.parametrize('event', ['passing', 'changing_lane'])
@pytest.mark.slow
def test_pipeline_reports_the_scenario_event(event):
    _, tracked, _, right, owned, seen = synthetic(event, moving_camera=False)
    assert owned >= 1 and right == owned
    assert seen.most_common(1)[0][0] == event


def levels_on_truth(event, period_s):
    """(event, level) counts of the scenario's exact boxes, with the minimum time to contact."""
    scene = Scene(event, frames=40)
    tracker, classifier, levels, ttcs = Tracker(), EventClassifier(), Counter(), []
    for index in range(scene.frames):
        _, boxes = scene.render(index)
        tracker.update([(x0, y0, x1 - x0, y1 - y0) for _, _, (x0, y0, x1, y1) in boxes],
                       period_s=0.04)
        for track in tracker.confirmed():
            found = classifier.classify(track, scene.size, period_s)
            ttc = time_to_contact(track, period_s)
            ttcs.append(ttc)
            # vectors that expand as the exact box grows allow the box's own time to contact
            levels[found, classifier.level(track.track_id, found, ttc, period_s,
                                           ContactTimes(ttc, ttc), True)] += 1
    return levels, np.nanmin(ttcs)


@pytest.mark.slow
def test_only_a_vehicle_closing_in_ahead_is_an_error():
    """
    Only a vehicle closing in ahead is an error.

    The car slowing ahead at 20 Hz comes within 2 s; a car entering from behind has a box
    that grows faster still (more of it comes into view), but it is beside the ego vehicle,
    not in its path: WARN.
    """
    ahead, ahead_ttc = levels_on_truth('slowing_ahead', 0.05)
    assert ahead_ttc < 2.0 and ahead['slowing_ahead', 'ERROR'] > 0
    behind, behind_ttc = levels_on_truth('approaching_from_behind', 0.05)
    assert behind_ttc < 1.0 and {level for _, level in behind} == {'WARN'}


def test_lateral_offset_regions():
    config = EventConfig()
    size = (640, 360)
    assert lateral_offset(320, 359, size, config) == pytest.approx(0.0)
    assert abs(lateral_offset(320 + 0.35 * 640, 360, size, config)) == pytest.approx(1.0)
    # The same offset further up the image, towards the vanishing point.
    assert lateral_offset(320 - 0.35 * 640 * 0.5, 270, size, config) == pytest.approx(-1.0)


def settled_classifier(track_id=1):
    """Return an EventClassifier that has voted on a full window of the track's frames."""
    classifier = EventClassifier()
    track = Track(track_id, (300, 200, 40, 40), 0, 1,
                  boxes=deque([(0, (300, 200, 40, 40)), (1, (300, 200, 40, 40))]))
    for _ in range(window_frames(classifier.config, PERIOD_S)):
        classifier.classify(track, (640, 360), PERIOD_S)
    return classifier


def test_time_to_contact_and_level():
    track = Track(1, (0, 0, 10, 10), 0, 5, scale_rate=0.04)
    assert time_to_contact(track, 0.04) == pytest.approx(1.0)
    classifier = settled_classifier(track_id=1)
    for event in ('slowing_ahead', 'changing_lane'):  # closing in on the ego vehicle's path
        assert level_of(classifier, event, 1.0, 1.0) == 'ERROR'
        assert level_of(classifier, event, 5.0, 1.0) == 'WARN'
        assert level_of(classifier, event, float('nan'), 1.0) == 'WARN'
    for event in ('passing', 'approaching_from_behind', 'moving_vehicle'):  # beside, or away
        assert level_of(classifier, event, 1.0, 1.0) == 'WARN'
    receding = Track(2, (0, 0, 10, 10), 0, 5, scale_rate=-0.02)
    assert np.isnan(time_to_contact(receding, 0.04))


def test_a_box_ahead_that_grows_without_its_vectors_is_not_slowing_ahead():
    """
    A box ahead that grows without its vectors is not slowing ahead.

    A box in the ego lane growing 3 % a frame (contact in 1.3 s at 25 fps) slows down in front,
    unless the vectors in it keep contact further off than ``min_scale_rate`` means (4 s):
    then it grew by joining something, and is a moving vehicle. Vectors that allow contact
    within that, or cannot say, leave the box's growth to decide.
    """
    boxes = deque((frame, (300 - 3 * frame, 230 - 2 * frame, 40 * 1.03 ** frame,
                           30 * 1.03 ** frame)) for frame in range(6))
    track = Track(1, boxes[-1][1], 0, 5, boxes=boxes)
    events = [EventClassifier().classify(track, (640, 360), PERIOD_S, contact)
              for contact in (UNKNOWN_CONTACT, ContactTimes(3.0, float('inf')),
                              ContactTimes(4.0, float('inf')),
                              ContactTimes(float('inf'), float('inf')))]
    assert events == ['slowing_ahead', 'slowing_ahead', 'moving_vehicle', 'moving_vehicle']


@pytest.mark.parametrize('contact, event', [
    (ContactTimes(2.0, 3.5), 'slowing_ahead'), (ContactTimes(2.0, 4.0), 'moving_vehicle'),
    (ContactTimes(2.0, float('inf')), 'moving_vehicle'), (UNKNOWN_CONTACT, 'moving_vehicle')])
def test_a_box_ahead_whose_vectors_close_in_is_slowing_ahead_however_it_grows(contact, event):
    """
    A box ahead whose vectors close in is slowing ahead, whether or not the box grows.

    A lead car's box is all of it in one frame and a part of it in the next (its roof's
    middle, where the rest of its evidence stood too little): the box shrinks, but the vectors
    in it still expand as the car does. Where they reach contact within what
    ``min_scale_rate`` means (4 s) even at their slowest (``expansion_k`` standard errors
    below their rate), it closes in; where they may not, or cannot say, the box's shrinking
    says it does not.
    """
    frames = [(0, (300, 200, 40, 30)), (1, (302, 201, 37, 28)), (2, (301, 200, 40, 31)),
              (3, (303, 201, 37, 28)), (4, (310, 202, 24, 13))]
    track = Track(1, frames[-1][1], 0, 4, boxes=deque(frames))
    assert EventClassifier().classify(track, (640, 360), PERIOD_S, contact) == event


@pytest.mark.parametrize('contact, allow, reach', [
    (UNKNOWN_CONTACT, None, False), (ContactTimes(float('inf'), float('inf')), False, False),
    (ContactTimes(3.0, 5.0), True, False), (ContactTimes(1.0, 3.9), True, True),
    (ContactTimes(4.0, 4.0), False, False)])
def test_the_vectors_bounds_allow_and_reach_contact_within_the_time_given(contact, allow,
                                                                          reach):
    """Within 4 s (1 / min_scale_rate 0.25): allowed at the soonest, reached at the latest."""
    assert vectors_allow_contact(contact, 4.0) is allow
    assert vectors_reach_contact(contact, 4.0) is reach


def test_vectors_that_keep_contact_further_off_overrule_an_error():
    """
    Vectors that keep contact further off overrule an error, and an error needs them.

    A box that grew by joining (a car alongside and the bonnet's edge) reads contact in a
    fraction of a second; the vectors in it allow no contact within ``ttc_error_s``: WARN.
    Where they allow it the box's time to contact decides; where they cannot say (too few, no
    camera model) the box's growth alone is a WARN.
    """
    classifier = settled_classifier(track_id=1)
    assert level_of(classifier, 'slowing_ahead', 0.1, float('inf')) == 'WARN'
    assert level_of(classifier, 'slowing_ahead', 0.1, 2.5) == 'WARN'
    assert level_of(classifier, 'slowing_ahead', 0.1, 1.5) == 'ERROR'
    assert level_of(classifier, 'slowing_ahead', 3.0, 1.5) == 'WARN'
    # vectors at exactly ttc_error_s do not allow contact within it
    assert level_of(classifier, 'slowing_ahead', 0.1, 2.0) == 'WARN'
    assert level_of(classifier, 'slowing_ahead', 0.1, float('nan')) == 'WARN'


@pytest.mark.parametrize('rate, event', [(0.007, 'passing'), (0.0, 'moving_vehicle'),
                                         (-0.007, 'moving_vehicle')])
def test_a_side_lane_vehicle_receding_slowly_is_passing(rate, event):
    """
    A side lane vehicle receding slowly is passing.

    A car in the lane to the left (960x540, vanishing point (480, 270)) converging on the
    vanishing point by 0.7 % a frame: it shrinks and rises too slowly to tell (0.7 %, 0.8 px
    a frame) but its bottom centre moves 3 px a frame along its lane, towards the vanishing
    point. Standing still in the image, or moving away from the vanishing point, it is not
    passing.
    """
    vanishing, size = np.array([480.0, 270.0]), (960, 540)
    foot = np.array([120.0, 384.0])
    tracker, classifier, events = Tracker(), EventClassifier(), []
    for frame in range(12):
        scale = (1 - rate) ** frame
        x, y = vanishing + (foot - vanishing) * scale
        w, h = 140 * scale, 80 * scale
        tracker.update([(x - w / 2, y - h, w, h)], period_s=0.04)
        events += [classifier.classify(t, size, PERIOD_S) for t in tracker.confirmed()]
    assert events[-1] == event


def test_a_side_lane_vehicle_sliding_sideways_is_not_passing():
    """
    A side lane vehicle sliding sideways is not passing.

    Its bottom centre nears the vanishing point too, but across its lane, not along it:
    a slow cut-in, not a vehicle pulling ahead.
    """
    size = (960, 540)
    tracker, classifier, events = Tracker(), EventClassifier(), []
    for frame in range(12):
        tracker.update([(50.0 + 2.0 * frame, 300.0, 140.0, 80.0)], period_s=0.04)
        events += [classifier.classify(t, size, PERIOD_S) for t in tracker.confirmed()]
    assert events and 'passing' not in events


def track_of(boxes, track_id=1):
    """Return a track whose history is these (x, y, w, h) boxes on frames 0, 1, ..."""
    history = deque(enumerate(boxes))
    return Track(track_id, boxes[-1], 0, len(boxes) - 1, hits=len(boxes), boxes=history)


def foot_box(foot_x, foot_y, size):
    """Return a square box standing on road point (foot_x, foot_y)."""
    return (foot_x - size / 2, foot_y - size, size, size)


# 640x360, horizon row 180, lane width 0.5 * 640 at the bottom: at row 270 (halfway down to the
# bottom) the lane is 160 px wide, its right edge (o = 1) at x = 400.
LANE = EventConfig(ego_lane_width=0.5)


@pytest.mark.parametrize('foot_x, growth, event', [
    (400.0, 2.0, 'slowing_ahead'),  # on the lane edge, |o| = 1: in the ego lane
    (401.0, 2.0, 'moving_vehicle'),  # just outside it
    (320.0, 0.0, 'moving_vehicle'),  # lane centre, holding its distance
])
def test_slowing_ahead_is_growing_in_the_ego_lane(foot_x, growth, event):
    """slowing_ahead needs |o| <= 1 and growth faster than min_scale_rate; a steady car is not."""
    boxes = [foot_box(foot_x, 270.0, 40.0 + growth * frame) for frame in range(5)]
    assert EventClassifier(LANE).classify(track_of(boxes), (640, 360), PERIOD_S) == event


@pytest.mark.parametrize('side', ['left', 'right'])
def test_approaching_from_behind_at_a_side_edge(side):
    """A side-lane car held by its own side of the image, its inner edge moving in 4 px a frame."""
    widths = [60.0 + 4 * frame for frame in range(5)]
    boxes = [(0.0 if side == 'left' else 640.0 - w, 240.0, w, 60.0) for w in widths]
    assert (EventClassifier().classify(track_of(boxes), (640, 360), PERIOD_S)
            == 'approaching_from_behind')


def test_vote_ties_go_to_the_newest_event():
    """The event is the most frequent of the last window frame events; ties go to the newest."""
    steady = [foot_box(320.0, 270.0, 40.0)] * 5
    closing = [foot_box(320.0, 270.0, 40.0 + 2 * frame) for frame in range(5)]
    classifier = EventClassifier(LANE)
    found = [classifier.classify(track_of(boxes), (640, 360), PERIOD_S)
             for boxes in (steady, closing, steady, closing, closing, steady)]
    assert found == ['moving_vehicle', 'slowing_ahead', 'moving_vehicle', 'slowing_ahead',
                     'slowing_ahead', 'slowing_ahead']


def test_time_to_contact_is_nan_unless_closing_in():
    """No growth, or no usable frame period, gives nan, not inf or an error."""
    assert np.isnan(time_to_contact(Track(1, (0, 0, 10, 10), 0, 5, scale_rate=0.0), 0.04))
    closing = Track(2, (0, 0, 10, 10), 0, 5, scale_rate=0.04)
    assert all(np.isnan(time_to_contact(closing, period)) for period in (0.0, float('nan')))


def test_error_only_below_ttc_error_s():
    """ERROR needs a time to contact below ttc_error_s (2 s); exactly 2 s is a WARN."""
    classifier = settled_classifier(track_id=1)
    assert level_of(classifier, 'slowing_ahead', 2.0, 1.0) == 'WARN'
    assert level_of(classifier, 'slowing_ahead', 1.99, 1.0) == 'ERROR'


def test_a_young_tracks_jitter_is_no_error():
    """
    A young tracks jitter is no error.

    A car standing ahead in the ego lane whose box size alternates 0 / +6 % (detection
    jitter, no motion): its first scale rates read under a second to contact, which used to
    raise slowing_ahead ERRORs on the second and fourth frame. A track needs a full window of
    events before an ERROR; a car really closing in still gets one.
    """
    def box(scale, bottom=340.0, width=60.0, height=50.0):
        return (480.0 - width * scale / 2, bottom - height * scale, width * scale,
                height * scale)

    def levels(boxes, period_s=0.04):
        tracker, classifier, seen = Tracker(), EventClassifier(), []
        for frame_boxes in boxes:
            tracker.update([frame_boxes], period_s=0.04)
            for track in tracker.confirmed():
                event = classifier.classify(track, (960, 540), period_s)
                ttc = time_to_contact(track, period_s)  # the vectors agree with the box
                seen.append(classifier.level(track.track_id, event, ttc, period_s,
                                             ContactTimes(ttc, ttc), True))
        return seen

    assert set(levels([box(1.06 if k % 2 else 1.0) for k in range(8)])) == {'WARN'}
    closing = levels([box(1.05 ** k) for k in range(12)])
    assert closing[:4] == ['WARN'] * 4 and 'ERROR' in closing[4:]


def track_on_frames(frames, boxes, track_id=1):
    """Return a track whose history is these (x, y, w, h) boxes on these frames of the stream."""
    frames = list(frames)
    return Track(track_id, boxes[-1], frames[0], frames[-1], hits=len(boxes),
                 boxes=deque(zip(frames, boxes)))


def test_a_side_lane_car_touching_the_bottom_edge_approaches_from_behind():
    """
    A side lane car touching the bottom edge approaches from behind.

    approaching_from_behind also counts a box touching the bottom of the image (not its
    side): a car in the right lane (o 1.16 -> 1.09 on the bottom row) whose inner edge moves
    in 4 px a frame; lifted 20 px off the bottom it is clear of every border and is not.
    """
    def boxes(bottom):
        return [(550.0 - 4 * k, bottom - 60.0, 60.0, 60.0) for k in range(5)]

    assert EventClassifier().classify(track_of(boxes(360.0)), (640, 360), PERIOD_S) \
        == 'approaching_from_behind'
    assert EventClassifier().classify(track_of(boxes(340.0)), (640, 360), PERIOD_S) \
        != 'approaching_from_behind'


@pytest.mark.parametrize('case', ['bottom', 'side'])
def test_changing_lane_needs_a_box_clear_of_the_image_border(case):
    """
    Changing lane needs a box clear of the image border.

    A box whose |o| falls faster than min_lateral_rate is changing_lane only when it is
    clear of the image border; the same motion touching the bottom (or its own side) edge is
    judged by the later rules: in the ego lane, holding its size (moving_vehicle) or growing
    (slowing_ahead).
    """
    size = (640, 360)
    if case == 'bottom':  # o 0.8 -> 0.6 at the bottom row, constant size
        def boxes(bottom):
            return [(320 + 0.8 * 224 - 30 - 11.2 * k, bottom - 60.0, 60.0, 60.0)
                    for k in range(5)]
        touching, clear, held = boxes(360.0), boxes(340.0), 'moving_vehicle'
    else:  # a close car held by the right border, its inner edge moving in 15 px a frame
        def boxes(right):
            return [(420.0 - 15 * k, 280.0, right - 420.0 + 15 * k, 60.0) for k in range(5)]
        touching, clear, held = boxes(640.0), boxes(620.0), 'slowing_ahead'
    o = [lateral_offset(x + w / 2, y + h, size, EventConfig()) for x, y, w, h in touching]
    assert (abs(o[-1]) <= 1
            and (abs(o[0]) - abs(o[-1])) / (4 * PERIOD_S) > EventConfig().min_lateral_rate)
    assert EventClassifier().classify(track_of(clear), size, PERIOD_S) == 'changing_lane'
    assert EventClassifier().classify(track_of(touching), size, PERIOD_S) == held


def _growing(frames, rate):
    """Return a square box in the ego lane growing ``rate`` a frame."""
    return [(320 - 20 * (1 + rate) ** f, 300 - 40 * (1 + rate) ** f, 40 * (1 + rate) ** f,
             40 * (1 + rate) ** f) for f in frames]


def _sliding_in(frames, rate):
    """Give a box on row 340 (lane half-width 199.1 px), its offset falling ``rate`` a frame."""
    return [(320 + (1.5 - rate * f) * 0.35 * 640 * 160 / 180 - 20, 300, 40, 40) for f in frames]


def _entering(frames, speed):
    """Give a left-lane box on the left border, its inner edge moving in ``speed`` px a frame."""
    return [(0.0, 240.0, 60.0 + speed * f, 60.0) for f in frames]


@pytest.mark.parametrize('make, rate, event', [
    (_growing, 0.007, 'moving_vehicle'), (_growing, 0.015, 'slowing_ahead'),
    (_sliding_in, 0.02, 'moving_vehicle'), (_sliding_in, 0.04, 'changing_lane'),
    (_entering, 0.8, 'moving_vehicle'), (_entering, 1.6, 'approaching_from_behind')])
def test_event_rates_are_per_second_across_lost_frames_and_frame_rates(make, rate, event):
    """
    Event rates are per second across lost frames and frame rates.

    The rules' rates are per second of the stream, not per box nor per frame: a track seen on
    every other frame (0, 2, ..., 8) moves twice as far between its boxes, and a camera at
    half the frame rate (12.5 fps) sees twice the motion a frame; each gets the same event as
    the track seen on every frame at 25 fps, on either side of min_scale_rate (0.25 /s),
    min_lateral_rate (0.75 /s) and min_speed (25 px/s).
    """
    every = EventClassifier().classify(track_on_frames(range(5), make(range(5), rate)),
                                       (640, 360), PERIOD_S)
    other = EventClassifier().classify(
        track_on_frames(range(0, 10, 2), make(range(0, 10, 2), rate)), (640, 360), PERIOD_S)
    half_rate = EventClassifier().classify(
        track_on_frames(range(5), make(range(0, 10, 2), rate)), (640, 360), 2 * PERIOD_S)
    assert every == other == half_rate == event


def test_a_box_the_vectors_are_not_read_for_decides_its_error_alone():
    """A still camera's box (no camera model: its vectors are not read) is an ERROR by itself."""
    classifier = settled_classifier(track_id=1)
    assert level_of(classifier, 'slowing_ahead', 1.0, float('nan'), False) == 'ERROR'
    assert level_of(classifier, 'slowing_ahead', 1.0, float('nan')) == 'WARN'
    assert level_of(classifier, 'slowing_ahead', 3.0, float('nan'), False) == 'WARN'
