"""The concepttree client and its example against a real stack (conftest.py starts it).

Run by CTest as python_client_test; by hand:
    PYTHONPATH=build/clients/python /usr/bin/python3 -m pytest -q clients/python/tests
"""
import subprocess
import sys
import threading
import time
from pathlib import Path

import grpc
import pytest

from concepttree import Client, ConceptTreeError, Decision, StackAddresses
from conftest import CTREE, SOURCE_DIR, TASK

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "predict.py"


def check_path(d: Decision, concepts) -> None:
    """A well-formed decision path: root first, each step's branch as its value says."""
    assert d.path, "the decision has no path"
    assert d.path[0].node == 0
    for s in d.path:
        assert s.concept in concepts
        assert s.went_left == (s.value <= s.threshold), str(s)


def test_example_predicts_a_skill_and_prints_its_decision_path(stack):
    with stack.client() as ct:
        skills = ct.skills(TASK)
    r = subprocess.run([sys.executable, str(EXAMPLE), "--stack-dir", str(stack.data), "--task", TASK,
                        "--image", str(stack.frame(0))], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].startswith("skill: ")
    assert lines[0][len("skill: "):] in skills, r.stdout
    nodes = [l for l in lines if l.strip().startswith("node ")]
    assert nodes, r.stdout
    for l in nodes:  # "node   0  concept = 0.1234 <= 0.5000 -> false"
        assert " = " in l and ("<=" in l or ">" in l) and ("-> true" in l or "-> false" in l), l
    assert lines[-1].strip().startswith("leaf "), r.stdout


def test_example_reports_a_bad_task_with_its_status_code(stack):
    r = subprocess.run([sys.executable, str(EXAMPLE), "--stack-dir", str(stack.data), "--task", "no-such-task",
                        "--image", str(stack.frame(0))], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1
    assert "policy.Predict: NOT_FOUND" in r.stderr, r.stderr


def test_predict_image_file_bytes_and_array(stack):
    with stack.client() as ct:
        skills = ct.skills(TASK)
        from_file = ct.predict(stack.frame(0), TASK)
        assert from_file.skill in skills
        assert from_file.decision_id and from_file.model_version.startswith(TASK)
        check_path(from_file, from_file.concepts)
        assert from_file.leaf > 0 and abs(sum(from_file.leaf_distribution.values()) - 1) < 1e-6
        # The stored decision is the one predicted.
        again = ct.explain(from_file.decision_id)
        assert (again.skill, again.path) == (from_file.skill, from_file.path)

        from_bytes = ct.predict(stack.frame(0).read_bytes(), TASK, dry_run=True)
        assert (from_bytes.skill, from_bytes.concepts) == (from_file.skill, from_file.concepts)

        np = pytest.importorskip("numpy")
        rows, cols = np.mgrid[0:240, 0:320]
        synthetic = np.stack([rows % 256, cols % 256, (rows + cols) % 256], axis=-1).astype(np.uint8)
        from_array = ct.predict(synthetic, TASK, dry_run=True)
        assert from_array.skill in skills
        check_path(from_array, from_array.concepts)
        with pytest.raises(ValueError, match=r"\(height, width, 3\)"):
            ct.predict(synthetic[:, :, 0], TASK)
        # The same pixels as an array decide as the PNG does (PIL decodes it where installed).
        try:
            from PIL import Image
        except ImportError:
            return
        pixels = np.asarray(Image.open(stack.frame(0)).convert("RGB"))
        decoded = ct.predict(pixels, TASK, dry_run=True)
        assert (decoded.skill, decoded.path) == (from_file.skill, from_file.path)


def test_audit_explain_diagnose_intervene(stack):
    episode = "py-audit-1"
    with stack.client() as ct:
        skills = ct.skills(TASK)
        d = ct.predict(stack.frame(0), TASK, episode_id=episode, robot_id="py-robot", step=0)
        found = ct.audit(episode_id=episode)
        assert [x.decision_id for x in found] == [d.decision_id]
        assert found[0].robot_id == "py-robot" and found[0].step == 0 and found[0].path == d.path
        assert ct.audit(episode_id=episode, predicted_skill="no-such-skill") == []

        # Diagnose against another skill of the library; the suggested edits reach it.
        diagnosis = None
        for expected in (s for s in skills if s != d.skill):
            try:
                diagnosis = ct.diagnose(d.decision_id, expected_skill=expected)
                break
            except ConceptTreeError as e:  # a skill without a leaf in this small tree
                assert e.code == grpc.StatusCode.INVALID_ARGUMENT or e.code == grpc.StatusCode.NOT_FOUND, e
        assert diagnosis is not None, "no other skill of the library could be diagnosed"
        assert diagnosis.predicted_skill == d.skill
        assert diagnosis.skill_after_edit == diagnosis.expected_skill
        assert diagnosis.edits and diagnosis.concept in d.concepts

        fix = ct.intervene(d.decision_id, diagnosis.edits, operator_id="pytest")
        assert fix.new_skill == diagnosis.expected_skill
        assert fix.decision_id == d.decision_id and fix.operator_id == "pytest"
        assert fix.edits == pytest.approx(diagnosis.edits)
        assert fix.path != d.path
        assert ct.explain(d.decision_id).intervened
        assert [x.decision_id for x in ct.audit(episode_id=episode, intervened=True)] == [d.decision_id]
        assert ct.audit(episode_id=episode, intervened=False) == []


def test_watch_episode(stack, sim_robot):
    episode = "py-eval-1"
    with stack.client() as ct:
        seen_by_all, all_errors = [], []

        def watch_all():  # every episode, from now on: stops at our episode's end
            try:
                for e in ct.watch_episode(timeout_s=60):
                    if e.episode_id == episode:
                        seen_by_all.append(e)
                        if e.kind == "ended":
                            return
            except ConceptTreeError as e:
                all_errors.append(e)

        all_thread = threading.Thread(target=watch_all, daemon=True)
        all_thread.start()
        run = subprocess.Popen([CTREE, "episode", "run",
                                "--data", str(stack.data), "--task", TASK, "--robot", sim_robot.robot_id,
                                "--mode", "evaluation", "--episode-id", episode],
                               cwd=stack.root, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            events = None
            for _ in range(100):  # the episode is known to the gateway once RunEpisode started it
                try:
                    events = list(ct.watch_episode(episode, timeout_s=60))
                    break
                except ConceptTreeError as e:
                    assert e.code == grpc.StatusCode.NOT_FOUND, e
                    time.sleep(0.1)
            out, _ = run.communicate(timeout=90)
        finally:
            if run.poll() is None:
                run.kill()
                run.wait(timeout=10)
        assert run.returncode == 0, out
        assert events, "the episode's events never arrived"
        assert events[0].kind == "started" and events[-1].kind == "ended"
        assert all(e.episode_id == episode for e in events)
        sequences = [e.sequence for e in events]
        assert sequences == sorted(sequences) and len(set(sequences)) == len(sequences)
        decisions = [e for e in events if e.kind == "decision"]
        assert decisions and all(e.decision_id and e.skill for e in decisions)
        # Every decision of the episode is stored, with the skill the event named.
        stored = {d.decision_id: d.skill for d in ct.audit(episode_id=episode, limit=0)}
        assert {e.decision_id: e.skill for e in decisions} == stored

        all_thread.join(timeout=60)
        assert not all_errors, all_errors
        assert seen_by_all, "watching every episode saw none of this one's events"
        assert {e.sequence for e in seen_by_all} <= set(sequences)


def test_train_follows_the_job_to_completion(stack, capsys):
    with stack.client() as ct:
        updates = []
        job = ct.train(TASK, steps=60, seed=1, progress=updates.append)
        assert job.state == "succeeded" and job.done and job.model_version.startswith(TASK)
        assert "val_step_accuracy" in job.metrics
        stages = [u.stage for u in updates]
        assert "concept_layer" in stages and stages[-1] == "finished"
        assert ct.get_job(job.job_id).model_version == job.model_version

        # The default display: a plain-text bar on stderr (tqdm's where installed).
        job2 = ct.train(TASK, steps=30, seed=2)
        assert job2.state == "succeeded" and job2.model_version != job.model_version
        err = capsys.readouterr().err
        assert "concept_layer" in err or "it/s" in err or "%" in err, err


def test_bad_requests_raise_the_status_code(stack, tmp_path):
    corrupt = tmp_path / "corrupt.png"
    corrupt.write_bytes(b"\x89PNG\r\n\x1a\n" + b"not really an image" * 4)
    with stack.client() as ct:
        with pytest.raises(ConceptTreeError) as unknown_task:
            ct.predict(stack.frame(0), "no-such-task")
        assert unknown_task.value.code == grpc.StatusCode.NOT_FOUND
        assert unknown_task.value.rpc == "policy.Predict" and "no-such-task" in unknown_task.value.details
        assert str(unknown_task.value).startswith("policy.Predict: NOT_FOUND: ")

        with pytest.raises(ConceptTreeError) as bad_image:
            ct.predict(corrupt, TASK)
        assert bad_image.value.code == grpc.StatusCode.INVALID_ARGUMENT, bad_image.value
        assert "PNG" in bad_image.value.details

        with pytest.raises(ConceptTreeError) as missing:
            ct.explain("no-such-decision")
        assert missing.value.code_name == "NOT_FOUND"

        d = ct.predict(stack.frame(0), TASK)
        with pytest.raises(ConceptTreeError) as bad_edit:
            ct.intervene(d.decision_id, {"no_such_concept": 1.0})
        assert bad_edit.value.code == grpc.StatusCode.INVALID_ARGUMENT

        with pytest.raises(FileNotFoundError):
            ct.predict(tmp_path / "missing.png", TASK)

    # Nothing listens there: UNAVAILABLE or DEADLINE_EXCEEDED, within the deadline.
    with Client(StackAddresses.from_base_port(stack.base_port + 7), deadline_s=2) as silent:
        with pytest.raises(ConceptTreeError) as down:
            silent.explain("x")
    assert down.value.code in (grpc.StatusCode.UNAVAILABLE, grpc.StatusCode.DEADLINE_EXCEEDED)


def test_addresses_from_stack_json(stack):
    saved = StackAddresses.from_stack_dir(stack.data)
    assert saved == StackAddresses.from_base_port(stack.base_port)
    assert saved.with_overrides(policy="127.0.0.1:1").policy == "127.0.0.1:1"
    with pytest.raises(FileNotFoundError):
        StackAddresses.from_stack_dir(stack.root / "nowhere")
    with pytest.raises(ValueError, match="not loopback"):
        Client(StackAddresses(policy="192.0.2.1:50053")).explain("x")


def test_mutual_tls_stack(stack):
    certs, data = stack.root / "certs", stack.root / "tls"
    subprocess.run(["bash", str(SOURCE_DIR / "scripts" / "make_certs.sh"), str(certs)], check=True,
                   capture_output=True, timeout=60)
    stack.started.append(data)
    stack.ctree("stack", "up", "--data", str(data), "--base-port", str(stack.base_port + 10), "--tls-dir", str(certs),
                "--services", "store", timeout=90)
    with Client.from_stack_dir(data, deadline_s=10) as ct:  # stack.json names the certificates
        assert ct.audit() == []
        with pytest.raises(ConceptTreeError) as no_task:
            ct.skills(TASK)
        assert no_task.value.code == grpc.StatusCode.NOT_FOUND  # it reached the store
    with Client.from_stack_dir(data, identity="viewer", deadline_s=10) as viewer:
        assert viewer.audit() == []
    with Client(StackAddresses.from_stack_dir(data), tls_dir="", deadline_s=3) as plain:
        with pytest.raises(ConceptTreeError) as refused:
            plain.audit()
    assert refused.value.code in (grpc.StatusCode.UNAVAILABLE, grpc.StatusCode.DEADLINE_EXCEEDED)
    with pytest.raises(FileNotFoundError, match="nobody.pem"):
        Client.from_stack_dir(data, identity="nobody")
