# Copyright 2026 The scrpe_ros authors
# SPDX-License-Identifier: Apache-2.0
"""
``scrpe identify ROBOT.yaml MEASUREMENTS.csv``: calibrate the error parameters.

MEASUREMENTS.csv (robot file units): a header row, then one row per measured
configuration; columns by name in any order (:mod:`scrpe_ros.calibration.measurements`): the N
joint
values (joint names or q1..qN), x, y, z of the measured point (the tool point, in the
measurement frame; or the columns of ``--point-columns``) and optionally qx, qy, qz, qw
(orientation; ``--orientation-columns``, ``--orientation-form`` rpy or rotvec for three
columns); other columns are ignored. ``--measured-in tool``: the rows are a fixed
target's point or pose in a frame the tool carries (a camera on the flange,
:mod:`scrpe_ros.calibration.measurement_frames`). Exit 1 when a ``--validate`` file is
predicted no better than before the fit (the result is written, not to be trusted).
Writes an errors YAML like config/errors/*.yaml and, with ``--output-robot``, the robot
file with the estimated base and tool; the rules (solver, loss, outliers,
identifiability, refusals) are in :mod:`scrpe_ros.calibration.identification`.
"""

from dataclasses import replace
import json
import os
import sys

import numpy as np

from .common import add_cache_arguments, add_force_argument, add_order_argument, \
    add_output_argument, add_robot_argument, check_outputs, robot_from_args, seed_value, \
    write_outputs
from .plots import check_plot_path, figure_bytes
from ..calibration.gravity_fit import chosen_fit, EMPIRICAL_LOAD_FACTOR, fit_load, \
    load_entry, load_summary, loaded_model, MIN_NEW_DIRECTION, MIN_TORQUE_SPREAD
from ..calibration.identifiability import CONTRADICTS, DEFAULT_TOLERANCE, MODELS
from ..calibration.identification import AUTO_LOSS, comparison_fit, DEFAULT_LOSS, \
    holdout_rows, Identifier, read_identification_data
from ..calibration.identification_report import report_document, validation_entry
from ..calibration.measurements import MEASURED_IN, ORIENTATION_FORMS
from ..calibration.relinearisation import LOSSES
from ..calibration.residual_statistics import repeat_noise
from ..model.description import Frame
from ..model.error_layout import ErrorValues
from ..model.errors_file import errors_file_data
from ..model.yaml_files import yaml_text
from ..model_loading import load_compiled_model, load_error_jacobian


#: Residual after the fit (per axis) over the repeat rows' noise that contradicts the model.
FAR_ABOVE_NOISE = 10.0
#: The model each fit is compared with (both error models; offsets stand alone).
COMPARED = {'hayati5': ('dh4',), 'dh4': ('hayati5',)}


def add_column_arguments(p) -> None:
    """Add the options that say what a row measures: columns, orientation form, frame."""
    p.add_argument('--point-columns', nargs='+', metavar='NAME',
                   help='the columns of the measured point (default x y z), or 3k names '
                        'for k points of one marker body (x1 y1 z1 x2 y2 z2 ...; a point '
                        'not seen in a row leaves its cells empty; needs --estimate-tool: '
                        "each point's tool point is estimated)")
    p.add_argument('--orientation-columns', nargs='+', metavar='NAME',
                   help='the columns of the measured orientation: 4 (quaternion, '
                        'default qx qy qz qw when present) or 3 (--orientation-form '
                        'rpy or rotvec)')
    p.add_argument('--orientation-form', choices=tuple(ORIENTATION_FORMS),
                   default='quaternion',
                   help='quaternion (x y z w); rpy: roll pitch yaw in rad, R = Rz(yaw) '
                        'Ry(pitch) Rx(roll) as URDF; rotvec: axis times angle in rad '
                        '(default quaternion)')
    p.add_argument('--measured-in', choices=MEASURED_IN, default='fixed',
                   help="fixed: each row is the tool's point or pose in a frame fixed in "
                        'the cell; tool: the point or pose of a target fixed in the cell, '
                        'in a frame carried by the tool (a camera on the flange seeing a '
                        'board); --estimate-tool then estimates tool -> camera, '
                        '--estimate-base the target (default fixed)')


def add_parser(sub) -> None:
    p = sub.add_parser('identify', help='identify error parameters from measured poses',
                       description='Estimate the 5N error parameters (and, on request, '
                                   'the base and tool transforms) from measured poses '
                                   'by robust Levenberg-Marquardt on the derived model; '
                                   'both error models are fitted and compared, the '
                                   'chosen one is written.')
    add_robot_argument(p)
    p.add_argument('measurements', metavar='MEASUREMENTS.csv',
                   help='joint values, x y z [qx qy qz qw] per row (robot file units; '
                        'columns by name, others ignored)')
    add_column_arguments(p)
    p.add_argument('--validate', nargs='+', default=[], metavar='FILE',
                   help='score other measurement files (same columns) in the fitted '
                        'measurement frame, without registering them again')
    add_order_argument(p, note='the order the node uses: a first-order fit applied at '
                               'second order leaves an O(eps^2) model error, about 1e-6 m '
                               'for mm/mrad errors and up to 1.6x the noise-limited '
                               'accuracy')
    p.add_argument('--model', choices=MODELS, default='hayati5',
                   help='hayati5: five errors per link; dh4: classic DH, beta fixed at 0; '
                        'offsets: joint offsets only (theta of revolute, d of prismatic '
                        'joints) (default hayati5)')
    p.add_argument('--estimate-base', action='store_true',
                   help='the measurements are in an unknown frame: register the nominal '
                        'points to them, then estimate the base transform with the errors')
    p.add_argument('--estimate-tool', action='store_true',
                   help='estimate the tool point (position data) or frame, starting '
                        "from the robot file's tool")
    p.add_argument('--fix', nargs='+', default=[], metavar='PARAM',
                   help='pin parameters at zero (theta3 beta2 d1 base_z tool_rx, or '
                        'JOINT.PARAM with a joint name: arm_5_joint.alpha)')
    p.add_argument('--free', nargs='+', default=[], metavar='PARAM',
                   help='fit parameters the model pins (names as --fix; a parameter '
                        'in both is refused)')
    p.add_argument('--loss', choices=(AUTO_LOSS,) + tuple(LOSSES), default=DEFAULT_LOSS,
                   help='auto: least squares, refitted with huber when the outlier test '
                        'finds outliers, or with cauchy when a robust fit finds a second '
                        'population (outliers off by one offset); or a robust loss '
                        'scaled by the median absolute '
                        f'deviation (default {DEFAULT_LOSS})')
    p.add_argument('--holdout', type=float, default=0.0, metavar='FRACTION',
                   help='keep this random fraction of the rows out of the fit and report '
                        'RMS/max on them before and after (default 0)')
    p.add_argument('--holdout-seed', type=seed_value, default=0, metavar='N',
                   help='seed of the random holdout (default 0)')
    p.add_argument('--tolerance', type=float, default=DEFAULT_TOLERANCE,
                   help='pivot tolerance of the identifiability rule '
                        f'(default {DEFAULT_TOLERANCE:g})')
    p.add_argument('--orientation-weight', type=float, default=None, metavar='L',
                   help='length units per radian for orientation residuals '
                        "(default: the robot's reach, sum of |a| + |d|)")
    add_gravity_load_argument(p)
    add_output_argument(p, 'ERRORS.yaml', required=True,
                        text='identified errors (robot file units), relative to the '
                             'robot file written by --output-robot when base or tool are '
                             'estimated')
    p.add_argument('--output-robot', metavar='ROBOT_OUT.yaml',
                   help='the robot file with the estimated base and tool')
    p.add_argument('--report', metavar='REPORT.json', help='write the JSON report')
    p.add_argument('--plot', metavar='FILE.png',
                   help='residual per measurement before and after (PNG, SVG, PDF)')
    add_force_argument(p)
    add_cache_arguments(p)
    p.set_defaults(run=run)


def add_gravity_load_argument(p) -> None:
    """Add ``--gravity-load [JOINT ...]`` (:mod:`scrpe_ros.calibration.gravity_fit`)."""
    p.add_argument('--gravity-load', nargs='*', metavar='JOINT',
                   help='fit a load term k * tau(q) per joint beside the errors (tau the '
                        "gravity torque from the robot file's inertial:, payload: and "
                        'gravity:): for the joints named, or with no names those whose '
                        'torque varies over the data enough to be told apart from a '
                        'joint offset (std >= 20 %% of its RMS, 5 %% of its column '
                        'beyond the geometric ones, and 100x the most compliant real '
                        'drive would move the rows by the residual deviation)')


def plot_residuals(path: str, robot, result) -> bytes:
    """Position residual per fitted row before and after, log scale: the file's bytes."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    index = result.rows + 1
    figure, axes = plt.subplots(figsize=(8, 4.5))
    axes.semilogy(index, result.residual_before[:, 0] / robot.length_scale, 'o-',
                  label='before (nominal model)')
    axes.semilogy(index, result.residual_after[:, 0] / robot.length_scale, 's-',
                  label=f'after ({result.model})')
    if result.holdout.size:
        axes.semilogy(result.holdout + 1, result.holdout_after[:, 0] / robot.length_scale,
                      'd', label='held out, after')
    axes.axhline(result.threshold / robot.length_scale, color='grey', linestyle=':',
                 label='outlier threshold')
    axes.set_xlabel('data row')
    axes.set_ylabel(f'position residual [{robot.length_unit}]')
    axes.set_title(f'{robot.name}: identification residuals')
    axes.grid(True, which='both', alpha=0.3)
    axes.legend()
    figure.tight_layout()
    return figure_bytes(figure, path)


def fitted_robot(robot, result, measured_in='fixed'):
    """
    Return the robot with the identified base and tool (the robot file --output-robot).

    Measured in the tool, the estimated "base" is the target's pose: the base stays; a
    marker body's tool points are the report's (``tool_points``): the tool stays.
    Gravity (given in the poses' frame) is turned with the base into the frame the new
    base is relative to, so that the robot written gives the gravity torques the fit
    used (its load term's ``mass_fingerprint`` is this robot's).
    """
    moved = measured_in != 'tool'
    base = result.base @ robot.base_matrix() if moved else robot.base_matrix()
    tool = robot.tool_matrix() if result.tool.ndim == 3 \
        else robot.tool_matrix() @ result.tool
    gravity = tuple(float(g) for g in result.base[:3, :3] @ np.asarray(robot.gravity)) \
        if moved else robot.gravity
    return replace(robot, errors=None, base=Frame.from_matrix(base),
                   tool=Frame.from_matrix(tool), gravity=gravity)


def run(args) -> int:
    check_outputs(args, args.output, args.output_robot, args.report, args.plot)
    check_plot_path(args.plot)
    for path in (args.output, args.output_robot, args.report, args.plot):
        if path and os.path.isdir(path):
            raise ValueError(f'{path}: a directory; not replacing it')
    if args.output_robot is None and (args.estimate_base or args.estimate_tool):
        raise ValueError('--estimate-base and --estimate-tool need --output-robot: the '
                         'errors are relative to the estimated base and tool')
    robot = robot_from_args(args)
    columns = {'point_columns': args.point_columns,
               'orientation_columns': args.orientation_columns,
               'orientation_form': args.orientation_form, 'measured_in': args.measured_in}
    data = read_identification_data(args.measurements, robot, **columns)
    checks = [(path, read_identification_data(path, robot, **columns))
              for path in args.validate]
    if args.orientation_weight is not None and not args.orientation_weight > 0:
        raise ValueError('--orientation-weight must be positive')
    if not 0 < args.tolerance < 1:
        raise ValueError('--tolerance must be between 0 and 1')
    for path, other in [(args.measurements, data)] + checks:
        if other.ignored:
            print(f'{path}: ignored columns {" ".join(other.ignored)}')
    held = holdout_rows(data, args.holdout, args.holdout_seed)
    weight = None if args.orientation_weight is None \
        else args.orientation_weight * robot.length_scale
    compiled = load_compiled_model(robot, args.order, cache_dir=args.cache_dir,
                                   use_cache=not args.no_cache)
    jacobian = load_error_jacobian(robot, args.order, cache_dir=args.cache_dir,
                                   use_cache=not args.no_cache, compiled=compiled)
    identifier = Identifier(compiled, jacobian, data, weight)
    options = {'fixed': args.fix, 'free': args.free, 'tolerance': args.tolerance,
               'loss': args.loss, 'estimate_base': args.estimate_base,
               'estimate_tool': args.estimate_tool, 'holdout': held}
    result = identifier.fit(args.model, **options)
    others = []
    for other in COMPARED.get(args.model, ()):
        try:
            others.append(comparison_fit(identifier, other, result, **options))
        except ValueError as exc:
            # The comparison is a comparison: a refused one does not undo the fit.
            print(f'  {other}: not fitted ({exc})')
    geometric, load = result, None
    if args.gravity_load is not None:
        result, load = fit_gravity_load(args, robot, identifier, result)
    estimated = [name for name, on in (('base', args.estimate_base),
                                       ('tool', args.estimate_tool)) if on]
    gravity_load = load.gravity_load if load is not None else {}
    validation = validations(robot, identifier, checks, result, gravity_load)
    # The comparison of the error models is of the geometric fits (the load term is
    # fitted on the chosen one only): reported beside the load term.
    doc = report_document(robot, result, data, args.order, () if load else others,
                          estimated, validation)
    if load is not None:
        doc['gravity_load'] = load_document(robot, load, geometric, data, args.order, others,
                                            estimated)
    relative = f'\nrelative to {args.output_robot}' if estimated else ''
    # Every output or none (a plot that cannot be drawn or a file that cannot be
    # written leaves none of them): all rendered first, then written together.
    written = fitted_robot(robot, result, args.measured_in)
    outputs = [(args.output, yaml_text(
        errors_file_data(written, result.values, gravity_load),
        header=f'Identified by scrpe identify ({args.model}, order {args.order}) from '
               f'{args.measurements}\nrobot file units ({robot.length_unit}, '
               f'{robot.angle_unit}){relative}'))]
    if args.output_robot:
        outputs.append((args.output_robot, yaml_text(
            written.to_yaml_dict(),
            header=f'{robot.source} with the base and tool identified by scrpe identify '
                   f'from {args.measurements}')))
    if args.report:
        outputs.append((args.report, json.dumps(doc, indent=2) + '\n'))
    if args.plot:
        outputs.append((args.plot, plot_residuals(args.plot, robot, result)))
    write_outputs(outputs)
    print_summary(robot, data, args, doc, result)
    if load is not None:
        print_load(robot, load, doc)
    return trust_status(robot, result, doc, data)


def validations(robot, identifier, checks, result, gravity_load) -> list:
    """Return the ``--validate`` entries: each file before and after (the load term too)."""
    zero = np.zeros_like(result.errors)
    return [validation_entry(
        robot, path, identifier.model.prediction_norms(other, zero, result.nominal_base,
                                                       result.nominal_tool),
        loaded_model(identifier.model, other, gravity_load, result.base, result.tool)
        .prediction_norms(other, result.errors, result.base, result.tool), other)
        for path, other in checks]


def fit_gravity_load(args, robot, identifier, result):
    """Return (the result with the load term, its LoadFit), or (result, None) for no joint."""
    if not robot.has_masses:
        raise ValueError(f'--gravity-load: the robot {robot.name!r} of {robot.source} has no '
                         'masses (inertial: per joint, from import-urdf or by hand)')
    unknown = [name for name in args.gravity_load if name not in robot.joint_names]
    if unknown:
        raise ValueError(f'--gravity-load: unknown joint {unknown[0]!r} (the robot has '
                         f'{" ".join(robot.joint_names)})')
    model = identifier.model
    rule = None
    joints = list(dict.fromkeys(args.gravity_load))
    if not joints:
        rule = (f'torque std >= {MIN_TORQUE_SPREAD:g} x its RMS over the fitted rows, '
                f'{MIN_NEW_DIRECTION:g} of its column beyond the geometric ones, and '
                f'{EMPIRICAL_LOAD_FACTOR:g}x the most compliant real drive would move the '
                'rows by the residual deviation')
    held = model.data.subset(result.holdout) if result.holdout.size else None
    if rule is None:
        load = fit_load(model, result, joints, held)
    else:
        joints, load = chosen_fit(model, result, held)
        if load is None:
            print(f'gravity_load: no joint chosen ({rule}): no load term')
            return result, None
    load.rule = rule
    std = ErrorValues.from_vector(robot.layout, load.geometric_std)
    changed = replace(result, errors=load.errors, base=load.base, tool=load.tool,
                      residual_after=load.residual_after, loss='linear', sigma=load.sigma,
                      threshold=load.threshold, outliers=load.outliers, std=std.links,
                      frame_std=np.concatenate([std.base, std.tool]))
    if held is not None:
        changed = replace(changed, holdout_after=load.holdout_after)
    return changed, load


def load_document(robot, load, geometric, data, order, others, estimated) -> dict:
    """
    Return the report's ``gravity_load``: k and their statistics, the geometric fit's RMS.

    ``geometric_only``: the position RMS of the geometric fit alone (fitted and held-out
    rows, file units) and the comparison of the error models (of the geometric fits).
    """
    out = {'fitted_rms': geometric.rms(geometric.residual_after)['position']
           / robot.length_scale}
    if geometric.holdout.size:
        out['holdout_rms'] = geometric.rms(geometric.holdout_after)['position'] \
            / robot.length_scale
    if others:
        out['comparison'] = report_document(robot, geometric, data, order, others,
                                            estimated)['comparison']
    entry = load_entry(robot, load, load.rule)
    entry['geometric_only'] = out
    return entry


def print_load(robot, load, doc) -> None:
    """Print the load term's lines: which joints (the rule), k, and the RMS it gains."""
    entry = doc['gravity_load']
    after = doc['residual_rms']['after']['position']
    geometric = entry['geometric_only']
    line = (f'gravity_load ({entry["rule"]}): {" ".join(load.joints)}; fitted rows position '
            f'RMS {geometric["fitted_rms"]:.6g} (geometric only) -> {after:.6g} '
            f'{robot.length_unit}')
    if 'holdout_rms' in geometric and 'holdout' in doc:
        line += (f'; held out {geometric["holdout_rms"]:.6g} -> '
                 f'{doc["holdout"]["rms"]["after"]["position"]:.6g}')
    print(line)
    for text in load_summary(robot, load):
        print(text)


def trust_status(robot, result, doc, data) -> int:
    """
    Say what the data say against the model; 1 when a validation file got worse.

    A session whose link errors sit many standard deviations beyond the small-error
    bound, or whose residual after the fit is over :data:`FAR_ABOVE_NOISE` times the
    noise its repeat rows show, contradicts the model (one line, the likely causes);
    a ``--validate`` file
    whose RMS after the fit is not below its RMS before: a warning naming it, status 1
    (the result is written, not to be trusted).
    """
    contradicting = [item['label'] for item in result.unsupported
                     if CONTRADICTS in item['reason']]
    if contradicting:
        print(f'the data contradict the robot model: {", ".join(contradicting)} '
              f'{"are" if len(contradicting) > 1 else "is"} pinned several standard '
              'deviations beyond the small-error bound; likely causes: a marker that '
              'moved during the session, the wrong robot file, mixed sessions')
    # A body's points are told apart: a configuration measured again is (q, point).
    noise = repeat_noise(data.q if data.point is None
                         else np.column_stack([data.q, data.point]), data.position)
    after = doc['residual_rms']['after']['position'] * robot.length_scale / np.sqrt(3)
    if noise is not None and after > FAR_ABOVE_NOISE * noise:
        print(f'the data contradict the robot model: the residual after the fit '
              f'({after / robot.length_scale:.3g} {robot.length_unit} per axis) is '
              f'{after / noise:.0f}x the noise the repeat rows show '
              f'({noise / robot.length_scale:.3g}); likely causes: a marker that moved '
              'during the session, the wrong robot file, mixed sessions')
    status = 0
    for entry in doc.get('validation', ()):
        if not entry['after']['rms'] < entry['before']['rms']:
            print(f'scrpe identify: warning: {entry["file"]}: position RMS after the fit '
                  f'{entry["after"]["rms"]:.6g} {robot.length_unit} is not below its RMS '
                  f'before ({entry["before"]["rms"]:.6g}): the fit does not predict this '
                  'file; the result is written, not to be trusted', file=sys.stderr)
            status = 1
    return status


def print_summary(robot, data, args, doc, result) -> None:
    """Print the lines the docs quote: rank, RMS before -> after, holdout, outliers."""
    length, angle = robot.length_unit, robot.angle_unit
    ident = doc['identifiability']
    identified = ident['rank'] - len(doc['unsupported'])
    print(f'{robot.name}: {doc["fitted"]} of {data.count} measurements fitted, '
          f'{identified} of {ident["parameters"]} parameters identified ({args.model}, '
          f'order {args.order}, {doc["loss"]} loss), condition number '
          f'{ident["condition_number"] or float("inf"):.3g}')
    for item in result.unsupported:
        print(f'  {item["label"]} kept at zero: {item["reason"]}')
    before, after = doc['residual_rms']['before'], doc['residual_rms']['after']
    given = doc.get('robot_file_as_given')
    print(f'fitted rows: position RMS {before["position"]:.6g} -> {after["position"]:.6g} '
          f'{length} (max {doc["residual_max"]["after"]["position"]:.6g}; without outliers '
          f'RMS {doc["residual_without_outliers"]["rms"]["position"]:.6g})'
          + (f'; orientation RMS {before["orientation"]:.6g} -> '
             f'{after["orientation"]:.6g} {angle}' if data.rotation is not None else ''))
    if given:
        print(f'  before: {doc["before"]}; the robot file as given: position RMS '
              f'{given["rms"]["position"]:.6g} {length}')
    if 'holdout' in doc:
        h = doc['holdout']
        print(f'held-out rows ({len(h["rows"])}): position RMS '
              f'{h["rms"]["before"]["position"]:.6g} -> {h["rms"]["after"]["position"]:.6g} '
              f'{length} (max {h["max"]["after"]["position"]:.6g}; without outliers RMS '
              f'{h["without_outliers"]["rms"]["position"]:.6g})')
    for entry in doc.get('validation', ()):
        print(f'validation {entry["file"]} ({entry["rows"]} rows): position RMS '
              f'{entry["before"]["rms"]:.6g} -> {entry["after"]["rms"]:.6g} {length} '
              f'(max {entry["before"]["max"]:.6g} -> {entry["after"]["max"]:.6g})')
        for point in entry.get('points', ()):
            print(f'  point {point["point"]} ({point["rows"]} rows): position RMS '
                  f'{point["before"]["rms"]:.6g} -> {point["after"]["rms"]:.6g} {length}')
    outliers = doc['outliers']
    if outliers:
        listed = ', '.join(f'{o["row"]}{" " + o["point"] if "point" in o else ""} '
                           f'({o["position"]:.3g})' for o in outliers[:10])
        print(f'outliers (data row, position residual {length}; threshold '
              f'{doc["outlier_threshold"]:.3g}): {listed}'
              + (f' and {len(outliers) - 10} more' if len(outliers) > 10 else ''))
    for trade in ident['trade_offs']:
        print(f'  {trade["parameter"]} trades off against {" ".join(trade["with"])}: '
              'kept at zero')
    for point in doc.get('tool_points', ()):
        xyz = ' '.join(f'{v:.6g}' for v in point['xyz'])
        print(f'tool point {point["point"]}: xyz [{xyz}] {length}, {point["fitted"]} rows, '
              f'position RMS {point["residual_rms"]["before"]:.6g} -> '
              f'{point["residual_rms"]["after"]:.6g} {length}')
    for frame in ('base', 'target', 'tool'):
        if frame in doc:
            xyz = ' '.join(f'{v:.6g}' for v in doc[frame]['xyz'])
            rpy = ' '.join(f'{v:.6g}' for v in doc[frame]['rpy'])
            print(f'{frame}: xyz [{xyz}] {length}, rpy [{rpy}] {angle}')
    if 'comparison' in doc:
        for model in doc['comparison']['models']:
            print(f'  {model["model"]}: position RMS '
                  f'{model["residual_rms"]["position"]:.6g} {length}')
        print(f'better fit: {doc["comparison"]["better"]} (x'
              f'{doc["comparison"]["position_rms_ratio"] or float("nan"):.3g})')
