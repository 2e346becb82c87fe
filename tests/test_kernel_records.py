"""The kernels' named records (shoulder_pin.kernels.records): layouts that tile their buffers, and records
that are views of the buffers their owners hold (issue 13, item 3)."""

from __future__ import annotations

import numpy as np

from shoulder_pin.kernels import records


def test_scratch_columns_tile_the_row():
    """The per-muscle scratch row: consecutive, non-overlapping column ranges of the stated widths."""
    names = ("SCRATCH_P", "SCRATCH_S", "SCRATCH_OUT", "SCRATCH_BEST", "SCRATCH_GRAD", "SCRATCH_T1B", "SCRATCH_T2B",
             "SCRATCH_ADJ_OUT", "SCRATCH_JAC", "SCRATCH_BEST_JAC")
    widths = (3, 3, 8, 13, 7, 3, 3, 8, records.JACOBIAN, records.JACOBIAN)
    start = 0
    for name, width in zip(names, widths):
        span = getattr(records, name)
        assert (span.start, span.stop, span.step) == (start, start + width, None), name
        start = span.stop
    assert records.SCRATCH_WIDTH == start == 134
    assert records.BEST_CANDIDATE_T2 + 3 == records.SCRATCH_BEST.stop - records.SCRATCH_BEST.start
    assert records.ARM_SCRATCH_ROWS == records.ARM_E_NEXT + 1 == 7
    assert records.TAPE_VERSIONS + 2 == records.TAPE_COLUMNS


def test_path_workspace_records_are_its_buffers(model):
    """Every array of the path kernel's records is the workspace's own (no copy), and the tuples the
    kernel is called with hold the records' fields in their order."""
    from shoulder_pin.kernels.workspace import PathWorkspace
    from shoulder_pin.paths.assemble import path_plan

    ws = PathWorkspace(path_plan(model), parallel=False)
    assert ws.scratch.shape[1] == records.SCRATCH_WIDTH and ws.tape_jac.shape[1] == records.JACOBIAN
    for record, args in ((ws.path_plan, ws._plan_args), (ws.path_buffers, ws._buffer_args),
                         (ws.path_tape, ws._tape_args), (ws.schedule, ws._schedule_args)):
        assert type(args) is tuple and len(args) == len(record._fields)
        for field, value in zip(record._fields, args):
            assert value is getattr(record, field)
    assert ws.path_buffers.lengths is ws.lengths and ws.path_buffers.seen is ws.seen
    assert ws.path_tape.entries is ws.tape and ws.path_tape.xf_force is ws.xf_force
    assert ws.path_plan.slot_gradient is ws.slot_gradient and ws.schedule.order is ws.muscle_order


def test_pose_qp_records_are_its_buffers(model):
    """The QP fill's records hold the PoseQP's buffers (filled in place by every tick)."""
    from shoulder_pin.statics.layout import PoseQP
    from shoulder_pin.statics.options import StaticsOptions

    pr = PoseQP(model, StaticsOptions())
    terms = records.PoseTerms(*pr._pose_terms)
    qp = records.QPArrays(*pr._qp_arrays)
    layout = records.QPLayout(*pr._qp_layout)
    assert terms.arms is pr.ws.arms and terms.f_act is pr.ws.f_act and terms.tau_req is pr.tau_req
    assert np.shares_memory(terms.subtree_gh, pr.ws.subtree) and np.shares_memory(terms.R_scapula, pr.R)
    assert qp.H is pr.H and qp.A is pr.A and qp.F0 is pr.F0_gh and qp.G is pr.G_gh
    assert layout.scale is pr.scale and layout.S is pr.S
    frames = records.JointFrames(*pr._joint_frames())
    assert frames.rotation is pr.joint_R and np.shares_memory(frames.dqelv_domega, pr.gh.rates)


def test_path_kernel_parameters_are_the_records_fields():
    """The path kernel's entry points take the records' fields flat, in the records' order (what
    PathWorkspace.run passes): a parameter out of order or missing fails here, not silently."""
    import inspect

    from shoulder_pin.kernels import paths

    expected = ["R", "t", "q_elv"]
    for prefix, record in (("plan", records.PathPlanArrays), ("buf", records.PathBuffers), ("tape", records.PathTape)):
        expected += [f"{prefix}_{f}" for f in record._fields]
    expected.append("with_arms")
    for prefix, record in (("frames", records.JointFrames), ("schedule", records.MuscleSchedule)):
        expected += [f"{prefix}_{f}" for f in record._fields]
    for kernel in (paths.assemble_paths, paths.assemble_paths_parallel):
        assert list(inspect.signature(kernel.py_func).parameters) == expected, kernel.py_func.__name__
