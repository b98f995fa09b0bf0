"""Obstacle courses (tasks/course.py) and leg_obstacles policies on courses they never trained on
(hydraulic_hop.courses, analysis/courses.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_sizing import _checkpoint

from hydraulic_hop.analysis.courses import course_set
from hydraulic_hop.analysis.robustness import apply_overrides
from hydraulic_hop.config import ConfigError, load_task_config
from hydraulic_hop.config.courses import CourseRanges, CoursesConfig
from hydraulic_hop.courses import main, run
from hydraulic_hop.envs.make import make_env_from_config
from hydraulic_hop.learn.rollouts import leg_episode_metrics, run_episode
from hydraulic_hop.tasks.course import Course, load_courses, moved, save_courses

PAPER_A = Course(((0.4, 0.35, 0.1), (1.6, 0.45, 0.1), (3.2, 0.60, 0.1)), 3.6)


def test_paper_as_course_is_the_tasks_and_lies_within_the_default_ranges():
    assert Course.of_task(load_task_config("leg_obstacles")) == PAPER_A
    r = CourseRanges()
    x = [b[0] for b in PAPER_A.boxes]
    assert r.boxes[0] <= len(PAPER_A.boxes) <= r.boxes[1]
    assert r.first[0] <= x[0] <= r.first[1]
    assert all(r.spacing[0] <= b - a <= r.spacing[1] for a, b in zip(x, x[1:]))
    assert all(r.height[0] <= b[1] <= r.height[1] and r.width[0] <= b[2] <= r.width[1]
               for b in PAPER_A.boxes)
    assert PAPER_A.end - x[-1] == pytest.approx(r.end_margin)


def test_a_generated_set_is_its_seeds_and_keeps_to_its_ranges():
    r = CourseRanges()
    courses = course_set(CoursesConfig(n=200, seed=7), None)
    assert courses == course_set(CoursesConfig(n=200, seed=7), None)
    assert courses != course_set(CoursesConfig(n=200, seed=8), None)
    counts = {len(c.boxes) for c in courses}
    assert counts == {2, 3, 4}  # every count of the range is drawn
    for c in courses:
        x = [b[0] for b in c.boxes]
        assert r.first[0] <= x[0] <= r.first[1]
        assert all(r.spacing[0] <= b - a <= r.spacing[1] for a, b in zip(x, x[1:]))
        assert all(r.height[0] <= b[1] <= r.height[1] and r.width[0] <= b[2] <= r.width[1]
                   for b in c.boxes)
        assert c.end == pytest.approx(x[-1] + r.end_margin)


def test_a_moved_course_shifts_and_lifts_each_box_within_bounds():
    rng = np.random.default_rng(0)
    shifts, lifts = [], []
    for _ in range(200):
        c = moved(PAPER_A, rng, 0.1, 0.05)
        for (x0, h0, w0), (x1, h1, w1) in zip(PAPER_A.boxes, c.boxes):
            shifts.append(x1 - x0)
            lifts.append(h1 - h0)
            assert w1 == w0
        assert c.end - c.boxes[-1][0] == pytest.approx(PAPER_A.end - PAPER_A.boxes[-1][0])
    assert max(np.abs(shifts)) <= 0.1 and max(np.abs(lifts)) <= 0.05
    assert max(np.abs(shifts)) > 0.09 and max(np.abs(lifts)) > 0.045  # the bounds are reached


def test_a_course_builds_its_boxes_into_the_model():
    """Its overrides give the env's MuJoCo model one box geom per box, standing on the ground
    where the course says, and the task its end line; the rail reaches past it."""
    task = load_task_config("leg_obstacles")
    course = Course(((0.5, 0.3, 0.12), (2.1, 0.55, 0.08)), 6.2)
    changed = apply_overrides(task, course.overrides(task))
    assert changed.leg.course_end == 6.2 and changed.leg.start_ranges == []
    assert changed.leg.model.rail_max >= 6.2 + 1.0
    # as many decisions per metre as paper A's course: 24 for its 3.6 m
    assert changed.leg.max_decisions == 42 == -(-24 * 6.2 // 3.6)
    short = apply_overrides(task, Course(((0.5, 0.3, 0.1),), 1.0).overrides(task))
    assert short.leg.max_decisions == task.leg.max_decisions  # never fewer than its own
    env = make_env_from_config(changed)
    model = env.base_env._env.physics.model
    for i, (x, height, width) in enumerate(course.boxes):
        geom = model.geom(f"obstacle_{i}")
        assert geom.pos == pytest.approx([x, 0.0, height / 2])
        assert geom.size[[0, 2]] == pytest.approx([width / 2, height / 2])
    with pytest.raises(KeyError):
        model.geom("obstacle_2")


@pytest.mark.parametrize(("boxes", "end", "message"), [
    (((0.4, 0.3, 0.1), (0.45, 0.3, 0.1)), 1.0, "overlaps or precedes box 0"),
    (((0.4, 0.3, 0.1),), 0.42, "must lie past the last box's far edge"),
    (((0.04, 0.3, 0.1),), 1.0, "wholly ahead of the start"),
    (((0.4, 0.0, 0.1),), 1.0, "positive height and width"),
    ((), 1.0, "at least one box"),
])
def test_a_course_the_ground_cannot_hold_is_a_one_line_error(boxes, end, message):
    with pytest.raises(ConfigError, match=message):
        Course(boxes, end)


def test_courses_round_trip_through_a_file_and_bad_files_are_named(tmp_path):
    path = tmp_path / "courses.json"
    courses = course_set(CoursesConfig(n=5, seed=1), None)
    save_courses(path, courses)
    assert load_courses(path) == courses
    path.write_text(json.dumps({"courses": [c.as_dict() for c in courses]}))
    assert load_courses(path) == courses  # a courses.json of the command
    for content, message in (("[", "is not JSON"), ("[]", "must hold a list of courses"),
                             ('[{"boxes": []}]', "must be {'boxes'")):
        path.write_text(content)
        with pytest.raises(ConfigError, match=message):
            load_courses(path)
    with pytest.raises(ConfigError, match="missing.json"):
        load_courses(tmp_path / "missing.json")


def test_ranges_that_would_stack_boxes_are_refused():
    with pytest.raises(ConfigError, match="course_ranges.spacing"):
        CourseRanges(spacing=[0.1, 1.0], width=[0.08, 0.15])
    with pytest.raises(ConfigError, match="course_ranges.boxes"):
        CourseRanges(boxes=[4, 2])


@pytest.fixture(scope="module")
def course_run(tmp_path_factory):
    """An untrained TD3 actor on leg_obstacles, saved as training would save it."""
    run_dir = tmp_path_factory.mktemp("obstacles")
    task = load_task_config("leg_obstacles", {"leg": {"max_decisions": 6}})
    return run_dir, task, _checkpoint(run_dir, task)


def test_paper_as_course_from_a_file_is_the_runs_own_episode(course_run, tmp_path):
    """Run on its own course (start ranges dropped, the rail long enough already), the policy's
    episode is the one a dm env of its own task gives, and its clearances are read from the
    1 ms foot path over the boxes it got over."""
    run_dir, task, agent = course_run
    save_courses(tmp_path / "paper_a.json", [PAPER_A])
    out = run([str(run_dir), f"set={tmp_path / 'paper_a.json'}", f"out={tmp_path / 'out'}",
               "progress=false"])
    (episode,) = out["episodes"][run_dir.name]
    want = leg_episode_metrics(run_episode(make_env_from_config(task, seed=0), agent.deployed),
                               task)
    assert episode["cleared"] == bool(want["success"])
    assert episode["collided"] == bool(want["collided"])
    assert episode["supply_volume_l"] == pytest.approx(want["supply_volume_l"], rel=1e-9)
    assert len(episode["clearance_m"]) == 3
    assert episode["boxes_passed"] == sum(c is not None for c in episode["clearance_m"])
    summary = out["summary"][run_dir.name]
    assert summary["courses"] == 1 and summary["cleared"] == int(episode["cleared"])
    assert summary["mean_boxes_passed"] == episode["boxes_passed"]
    first = episode["clearance_m"][0]
    assert summary["first_box_cleared"] == int(first is not None and first > 0.0)
    saved = json.loads((tmp_path / "out" / "courses.json").read_text())
    assert saved["courses"] == [PAPER_A.as_dict()]
    assert load_courses(tmp_path / "out" / "courses.json") == [PAPER_A]
    assert (tmp_path / "out" / "courses_paths.png").is_file()
    assert "| " + run_dir.name + " | " in (tmp_path / "out" / "courses.md").read_text()


def test_bad_input_is_a_one_line_error(course_run, tmp_path, capsys):
    run_dir, _, _ = course_run
    jump = tmp_path / "jump"
    jump.mkdir()
    _checkpoint(jump, load_task_config("leg_jump"))
    for argv, message in (([str(run_dir), "sett=moved"], "unknown key"),
                          ([str(run_dir), "n=0"], "n=0"),
                          ([str(run_dir), "course_ranges.spacing=[0.01,0.02]"],
                           "course_ranges.spacing"),
                          ([str(run_dir), f"set={tmp_path / 'none.json'}"], "none.json"),
                          ([str(jump)], "is a run of leg_jump"),
                          ([], "no run")):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, (argv, err)


# -- training on drawn courses (task.leg.course=random) ----------------------------------------
def _random_course_task(**randomize):
    return load_task_config("leg_obstacles", {"leg": {"course": "random", "start_ranges": []},
                                              "randomize": randomize})


def test_drawn_courses_are_each_simulations_own_and_equal_dm_envs_of_their_configs():
    """A training engine draws a course per episode and simulation (after its model levels);
    each simulation then runs exactly what a dm env of its config runs, and sees the course's
    first box ahead."""
    import torch
    from test_leg_randomize import _actions, _rollout_first, _steps
    from test_randomize import _assert_first_episode_equal

    task = _random_course_task(friction=[-0.5, 0.5])
    env = make_env_from_config(task, num_envs=3, seed=5, engine="batched", training=True)
    td = env.reset()
    engine = env.base_env.engine
    tasks = [engine.task_of(i) for i in range(3)]
    courses = [Course.of_task(t) for t in tasks]
    assert len(set(courses)) == 3 and PAPER_A not in courses
    assert len({t.leg.hydraulics.viscous_friction for t in tasks}) == 3  # the levels too
    for i, (t, course) in enumerate(zip(tasks, courses)):
        # four box slots, the unused ones past the rail
        assert len(t.leg.obstacles) == 4
        assert all(b[0] > t.leg.model.rail_max for b in t.leg.obstacles[len(course.boxes):])
        x, height, _ = course.boxes[0]
        foot_x = td["foot_position"][i, 0].item()
        assert td["context"][i].tolist() == pytest.approx([x - foot_x, height], abs=1e-6)
    actions = _actions(4, 3, 5)
    out = _steps(env, td, actions)
    for i, t in enumerate(tasks):
        reference = _rollout_first(make_env_from_config(t, seed=5 + i, engine="dm"),
                                   actions[:, i])
        _assert_first_episode_equal(out, i, reference)
    again = make_env_from_config(task, num_envs=3, seed=5, engine="batched", training=True)
    again.reset()
    assert [Course.of_task(again.base_env.engine.task_of(i)) for i in range(3)] == courses
    other = make_env_from_config(task, num_envs=3, seed=6, engine="batched", training=True)
    other.reset()
    assert Course.of_task(other.base_env.engine.task_of(0)) != courses[0]
    assert torch.isfinite(out["next", "reward"]).all()


def test_evaluations_keep_the_fixed_course_and_the_dm_engine_cannot_draw():
    task = _random_course_task()
    env = make_env_from_config(task, num_envs=2, seed=0, engine="batched")
    env.reset()
    assert Course.of_task(env.base_env.engine.task_of(0)) == PAPER_A
    with pytest.raises(ConfigError, match="task.leg.course=random .* env.engine=batched"):
        make_env_from_config(task, seed=0, engine="dm", training=True)
    with pytest.raises(ConfigError, match="task.leg.course=random .* leg_jump"):
        load_task_config("leg_jump", {"leg": {"course": "random"}})
    with pytest.raises(ConfigError, match="task.leg.start_ranges"):
        load_task_config("leg_obstacles", {"leg": {"course": "random"}})


@pytest.mark.parametrize("engine", ["dm", "batched"])
def test_the_two_box_view_sees_distance_height_and_width_of_the_next_two(engine):
    """course_view=two: (distance, height, width) of the next two boxes, the end line's
    (distance, 0, 0) where the course has no more; "next" is paper A's (distance, height)."""
    task = load_task_config("leg_obstacles")
    for course, view, want in (
            (PAPER_A, "two", lambda fx: [0.4 - fx, 0.35, 0.1, 1.6 - fx, 0.45, 0.1]),
            (Course(((0.5, 0.3, 0.12),), 1.5), "two",
             lambda fx: [0.5 - fx, 0.3, 0.12, 1.5 - fx, 0.0, 0.0]),
            (PAPER_A, "next", lambda fx: [0.4 - fx, 0.35])):
        changed = apply_overrides(task, {**course.overrides(task),
                                         "leg": {**course.overrides(task)["leg"],
                                                 "course_view": view}})
        env = make_env_from_config(changed, seed=0, engine=engine)
        td = env.reset()
        fx = td["foot_position"].reshape(-1)[0].item()
        assert td["context"].reshape(-1).tolist() == pytest.approx(want(fx), abs=1e-6)
        # the policy's observation carries it, scaled like every position
        assert env.observation_spec["observation"].shape[-1] == (
            make_env_from_config(task, seed=0).observation_spec["observation"].shape[-1]
            + (4 if view == "two" else 0))


def test_the_report_shows_each_course_sets_table(course_run, tmp_path):
    from test_sizing import _leg_sweep

    from hydraulic_hop.analysis.report import write_report
    from hydraulic_hop.analysis.runs import ReportError

    run_dir, _, _ = course_run
    out = run([str(run_dir), "n=2", "seed=3", "paths=1", f"out={tmp_path / 'set'}",
               "progress=false"])
    report = write_report([_leg_sweep(tmp_path / "runs")], courses=[tmp_path / "set"],
                          out=tmp_path / "out")
    (entry,) = report["course_sets"]
    assert entry["summary"] == out["summary"] and entry["count"] == 2
    md = (tmp_path / "out" / "report.md").read_text()
    assert "## The obstacle course: courses the policies never trained on" in md
    assert "2 courses generated from seed 3" in md
    cleared = out["summary"][run_dir.name]["cleared"]
    assert f"| {run_dir.name} | {cleared} of 2 | " in md
    # the foot path the command drew, drawn again from courses.json
    assert (tmp_path / "out" / "course_paths_1.png").is_file() and "course_paths_1.png" in md
    (drawn,) = json.loads((tmp_path / "set" / "courses.json").read_text())["paths"][run_dir.name]
    assert drawn["foot_x"][0] == pytest.approx(0.0, abs=0.05) and len(drawn["foot_x"]) > 100
    assert drawn["cleared"] == out["episodes"][run_dir.name][0]["cleared"]
    bad = tmp_path / "bad" / "courses.json"
    bad.parent.mkdir()
    bad.write_text(json.dumps({"courses": []}))
    with pytest.raises(ReportError, match="lacks its config, courses or summary"):
        write_report([_leg_sweep(tmp_path / "runs2")], courses=[bad.parent], out=tmp_path / "o")


def test_runs_of_other_recipes_meet_the_same_courses_each_on_its_own_task(tmp_path):
    """A policy trained on drawn courses (another episode limit, the two-box view) beside one
    of the fixed course: each runs its own task, both the same courses."""
    fixed, drawn = tmp_path / "fixed", tmp_path / "drawn"
    short = {"leg": {"max_decisions": 6}}
    fixed.mkdir(), drawn.mkdir()
    _checkpoint(fixed, load_task_config("leg_obstacles", short))
    _checkpoint(drawn, load_task_config("leg_obstacles", {"leg": {
        "max_decisions": 7, "course": "random", "course_view": "two", "start_ranges": []}}))
    out = run([str(fixed), str(drawn), "n=2", "paths=0", f"out={tmp_path / 'out'}",
               "progress=false"])
    assert sorted(out["episodes"]) == ["drawn", "fixed"]
    assert [e["course"] for e in out["episodes"]["drawn"]] == [0, 1]
    assert out["figures"] == []


# -- the curriculum (task.leg.course_levels) ---------------------------------------------------
def test_curriculum_levels_narrow_the_ranges_up_to_the_whole_at_the_top():
    r = CourseRanges()
    top = r.at_level(3, 4)
    assert (top.boxes, top.spacing, top.height) == (r.boxes, r.spacing, pytest.approx(r.height))
    low = r.at_level(0, 4)
    assert low.boxes == [2, 2] and low.first == r.first and low.width == r.width
    assert low.height == pytest.approx([0.2, 0.2 + 0.45 / 4])
    assert low.spacing == pytest.approx([1.3 - 0.125, 1.3 + 0.125])
    with pytest.raises(ConfigError, match="task.leg.course_levels=3 .* task.leg.course=random"):
        load_task_config("leg_obstacles", {"leg": {"course_levels": 3}})


def test_a_cleared_course_moves_its_simulation_up_and_a_failed_one_down():
    """The level moves at each simulation's reset by how its episode ended; its courses are
    drawn from that level's ranges; the training recording's figures are the levels' mean and
    the share at the top; a runtime state carries them."""
    from hydraulic_hop.physics import leg_kernel as K

    task = load_task_config("leg_obstacles", {"leg": {
        "course": "random", "start_ranges": [], "course_levels": 3}})
    env = make_env_from_config(task, num_envs=2, seed=0, engine="batched", training=True)
    env.reset()
    engine = env.base_env.engine
    assert engine.course_levels.tolist() == [0, 0]

    def end_episodes(cleared):
        for i, ok in enumerate(cleared):  # simulation i's episode: landed past the end, or not
            engine.state[i, K.LANDED] = 1.0 if ok else 0.0
            engine.state[i, K.COLLIDED] = 0.0
            engine.state[i, K.START_X] = -10.0 if ok else 0.0
        engine.reset(None)

    end_episodes([True, False])
    assert engine.course_levels.tolist() == [1, 0]  # up; down, but not below 0
    end_episodes([True, True])
    assert engine.course_levels.tolist() == [2, 1]
    end_episodes([True, False])
    assert engine.course_levels.tolist() == [2, 0]  # the top holds; down again
    assert engine.training_figures() == {"course_level_mean": 1.0, "course_level_top": 0.5}
    ranges = task.leg.course_ranges
    low = Course.of_task(engine.task_of(1))
    assert len(low.boxes) <= ranges.at_level(0, 3).boxes[1]
    assert max(b[1] for b in low.boxes) <= ranges.at_level(0, 3).height[1]
    saved = engine.runtime_state()
    engine.course_levels[:] = 0
    engine.set_runtime_state(saved)
    assert engine.course_levels.tolist() == [2, 0]


def test_a_curriculum_run_logs_its_levels(tmp_path):
    from hydraulic_hop.config import compose_train_config
    from hydraulic_hop.learn.train import run_training

    cfg = compose_train_config([
        "experiment=random_courses", "task.leg.course_levels=4", "task.leg.max_decisions=6",
        "env.num_envs=2", "algo.collector.total_frames=40", "algo.collector.init_random_frames=20",
        "algo.collector.frames_per_batch=10", "algo.optim.updates_per_batch=2",
        "algo.network.hidden_sizes=[16,16]", "algo.eval.every_frames=20", "progress=false"])
    run_training(cfg, tmp_path)
    header, *rows = (tmp_path / "metrics.csv").read_text().splitlines()
    columns = header.split(",")
    assert {"course_level_mean", "course_level_top"} <= set(columns)
    levels = [float(r.split(",")[columns.index("course_level_mean")]) for r in rows]
    assert all(0.0 <= v <= 3.0 for v in levels)
    from hydraulic_hop.recording.reader import read_recording

    series = read_recording(tmp_path / "training.rrd",
                            ["train/course_level_mean", "train/course_level_top"])["series"]
    assert list(series["train/course_level_mean"][1]) == pytest.approx(levels)
