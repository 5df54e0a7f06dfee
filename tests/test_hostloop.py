"""The host loop and its hooks (wfjax.train.hostloop) on a counter carry: stop reasons, Ctrl-C (first one
finishes the chunk, second one stops at once), checkpoint cadence, time limit, drop notices."""

from __future__ import annotations

import os
import signal

import pytest

from wfjax.train import hostloop
from wfjax.train.hostloop import LoopState, run_chunks


def counter(limit: int):
    """(step, finished) of a carry that counts chunks up to ``limit``."""
    return (lambda c: c + 1), (lambda c: c >= limit)


class Record(hostloop.Hook):
    def __init__(self):
        self.seen, self.closed = [], False

    def after_chunk(self, state):
        self.seen.append((state.carry, state.chunks, state.at_boundary))

    def close(self):
        self.closed = True


def test_runs_until_finished_and_closes_every_hook():
    step, finished = counter(5)
    rec = Record()
    state = LoopState(2, chunks=7)  # a resumed run: chunks count from the start of the run
    assert run_chunks(step, state, finished, [rec]) == "finished"
    assert state.carry == 5 and state.chunks == 10 and rec.closed
    assert rec.seen == [(3, 8, True), (4, 9, True), (5, 10, True)]


def test_finished_carry_runs_no_chunk():
    rec = Record()
    assert run_chunks(None, LoopState(5), counter(5)[1], [rec]) == "finished"
    assert rec.seen == [] and rec.closed


def test_first_stop_reason_wins_and_later_hooks_do_not_run():
    step, finished = counter(100)
    late = Record()
    limit = hostloop.TimeLimit(0.0)
    state = LoopState(0)
    assert run_chunks(step, state, finished, [limit, late]) == "time_limit"
    assert state.chunks == 1 and late.seen == [] and late.closed


def test_time_limit_not_reached_goes_on():
    step, finished = counter(3)
    assert run_chunks(step, LoopState(0), finished, [hostloop.TimeLimit(1e6)]) == "finished"


def sigint_in_chunk(at: set, times: int = 1):
    """A step sending itself ``times`` SIGINTs while computing chunk number ``c + 1`` for c in ``at``."""
    def step(c):
        if c in at:
            for _ in range(times):
                os.kill(os.getpid(), signal.SIGINT)
        return c + 1
    return step


def test_first_ctrl_c_finishes_the_chunk_then_stops(capsys):
    before = signal.getsignal(signal.SIGINT)
    interrupt = hostloop.Interrupt("notice: finishing")
    rec = Record()
    state = LoopState(0)
    assert run_chunks(sigint_in_chunk({3}), state, counter(100)[1], [rec, interrupt]) == "interrupt"
    assert state.carry == 4 and state.chunks == 4 and state.at_boundary  # the chunk running at Ctrl-C ended
    assert rec.seen[-1] == (4, 4, True) and interrupt.requested and not interrupt.forced
    assert "notice: finishing" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGINT) is before  # the handler is the loop's only


def test_second_ctrl_c_stops_at_once_mid_chunk():
    interrupt = hostloop.Interrupt("notice")
    state = LoopState(0)
    with pytest.raises(KeyboardInterrupt):
        run_chunks(sigint_in_chunk({2}, times=2), state, counter(100)[1], [interrupt])
    assert interrupt.forced and not state.at_boundary and state.chunks == 2


def test_keyboard_interrupt_from_a_hook_is_graceful_only_with_an_interrupt_hook():
    def boom(carry, chunks):
        if chunks == 2:
            raise KeyboardInterrupt

    step, finished = counter(100)
    state = LoopState(0)
    assert run_chunks(step, state, finished, [hostloop.OnChunk(boom), hostloop.Interrupt("n")]) == "interrupt"
    assert state.chunks == 2
    with pytest.raises(KeyboardInterrupt):
        run_chunks(step, LoopState(0), finished, [hostloop.OnChunk(boom)])


def test_a_ctrl_c_on_another_process_stops_this_one_at_the_same_boundary():
    """Several processes: the time limit is process 0's decision, a Ctrl-C anyone's. Here no Ctrl-C
    reached this process (nor process 0), but one reached another process from chunk 3 on."""
    asked = []

    def agree(flag, any_process=False):
        asked.append((bool(flag), any_process))
        return any_process and len(asked) >= 5

    state = LoopState(0, agree=agree)
    hooks = [hostloop.Interrupt("n"), hostloop.TimeLimit(1e6)]
    assert run_chunks(counter(100)[0], state, counter(100)[1], hooks) == "interrupt"
    assert state.chunks == 3 and asked == [(False, True), (False, False)] * 2 + [(False, True)]


class FakeCheckpoints:
    def __init__(self):
        self.saved = []

    def save(self, step, carry, meta):
        self.saved.append((step, meta["reason"]))


def saver(step=None):
    return hostloop.Saver(FakeCheckpoints(), lambda carry, chunks, reason: {"reason": reason}, step)


def test_saver_saves_a_step_once():
    s = saver(step=3)
    s.save(None, 3, "final")  # already saved (the step resumed from)
    s.save(None, 4, "periodic")
    s.save(None, 4, "final")
    assert s.checkpoints.saved == [(4, "periodic")] and s.step == 4


def test_cadence_every_episodes_before_the_end():
    """Episodes = 2 per chunk from 3: saves when 10 and 20 are passed, none at the last (the final save's)."""
    s = saver()
    cadence = hostloop.CheckpointCadence(s, 10, 0, 25, lambda c: min(3 + 2 * c, 25), start_episode=3)
    run_chunks(lambda c: c + 1, LoopState(0), lambda c: 3 + 2 * c >= 25, [cadence])
    assert s.checkpoints.saved == [(4, "periodic"), (9, "periodic")]  # 11 and 21 episodes


def test_cadence_every_chunks():
    s = saver()
    cadence = hostloop.CheckpointCadence(s, 0, 3, 100, lambda c: c, start_episode=0)
    run_chunks(lambda c: c + 1, LoopState(0), lambda c: c >= 10, [cadence])
    assert s.checkpoints.saved == [(3, "periodic"), (6, "periodic"), (9, "periodic")]


def test_cadence_min_interval_defers_a_due_checkpoint():
    """Every 2 chunks is due; a fake clock at 10 s per chunk and a 25 s floor: a due checkpoint
    waits for the first boundary 25 s after the last one (chunk 3 at 30 s, then chunk 6 at 60 s)."""
    s, t = saver(), {"now": 0.0}
    cadence = hostloop.CheckpointCadence(s, 0, 2, 100, lambda c: c, start_episode=0, min_interval_s=25.0,
                                         clock=lambda: t["now"])

    def step(c):
        t["now"] += 10.0
        return c + 1

    run_chunks(step, LoopState(0), lambda c: c >= 9, [cadence])
    assert s.checkpoints.saved == [(3, "periodic"), (6, "periodic"), (9, "periodic")]


def test_cadence_min_interval_skips_every_save_of_a_short_run():
    s = saver()
    cadence = hostloop.CheckpointCadence(s, 10, 0, 25, lambda c: min(3 + 2 * c, 25), start_episode=3,
                                         min_interval_s=3600.0)
    run_chunks(lambda c: c + 1, LoopState(0), lambda c: 3 + 2 * c >= 25, [cadence])
    assert s.checkpoints.saved == []


def test_drop_notice_names_the_first_new_learner_once(capsys):
    def dropped(chunk):  # learners dropped by the end of a chunk
        return set() if chunk < 2 else {4} if chunk == 2 else {1, 4, 6}

    def describe(chunk, new):
        return {"learner": new[0], "setting": 0, "seed_index": new[0], "episode": 9}

    run_chunks(lambda c: c + 1, LoopState(0), lambda c: c >= 5, [hostloop.DropNotice(dropped, describe, 0)])
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["warning: 1 learner(s) dropped after a non-finite update (first: learner 4, setting 0, seed "
                   "index 4, episode 9); the others train on (on_nonfinite=drop)",
                   "warning: 2 learner(s) dropped after a non-finite update (first: learner 1, setting 0, seed "
                   "index 1, episode 9); the others train on (on_nonfinite=drop)"]


def test_host_dependent_decisions_are_the_agreed_ones():
    """With several processes each hook's clock decision goes through ``state.agree`` (process 0's
    flag) and a Ctrl-C through ``state.agree(..., any_process=True)``: a process whose own clock is
    past the limit goes on while process 0's says no, every due checkpoint waits for process 0's
    clock, and this process's own Ctrl-C stops every process at the next boundary."""
    asked = []

    def process_0_says_no(flag, any_process=False):  # process 0: no clock past its limit, no Ctrl-C
        asked.append((bool(flag), any_process))
        return bool(flag) if any_process else False

    s = saver()
    cadence = hostloop.CheckpointCadence(s, 0, 1, 100, lambda c: c, start_episode=0)
    interrupt = hostloop.Interrupt("notice")
    state = LoopState(0, agree=process_0_says_no)
    hooks = [cadence, interrupt, hostloop.TimeLimit(0.0)]
    assert run_chunks(counter(100)[0], state, counter(3)[1], hooks) == "finished"
    assert s.checkpoints.saved == [] and state.chunks == 3  # due every chunk, never agreed
    assert asked[:3] == [(True, False), (False, True), (True, False)] and len(asked) == 9
    asked.clear()
    assert run_chunks(sigint_in_chunk({1}), LoopState(0, agree=process_0_says_no), counter(100)[1], hooks) == "interrupt"
    assert interrupt.requested and asked[-1] == (True, True) and len(asked) == 5  # chunk 1 whole, chunk 2's Ctrl-C
