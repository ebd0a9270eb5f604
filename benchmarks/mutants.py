"""Named deliberate bugs, each of which the test suite must catch.

    python3 benchmarks/mutants.py [--list] [-k NAME ...] [--jobs 2] [-v] [--no-baseline]

Each mutant replaces one exact source snippet of one file. For each, the tree is copied to a
temporary folder (without .git and caches), the mutant applied there, and the tests that
guard it run in that copy with this python (cwd the copy, the copy first on PYTHONPATH, and
a check that ``cnnpath``'s modules are imported from it). The tests must fail: the mutant is
``killed``; if they pass it ``survived``. A snippet no longer in its file (code that moved)
makes the mutant ``stale``; guards pytest cannot find make it ``broken``. Before the mutants
the guarding tests run once on an unchanged copy and must pass (``--no-baseline`` skips
this). One line per mutant, then ``N killed, M survived``; the exit status is 1 when any
mutant survived, is stale or broken.

tests/test_mutants.py checks, cheaply and in the default suite, that every snippet is found
exactly once in the current tree and every guard names an existing test file.
"""

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
IGNORE = shutil.ignore_patterns(".git", "__pycache__", "*.egg-info", ".pytest_cache",
                                ".hypothesis", "*.pyc", "build", "dist")
PACKAGES = ("netlist", "devices", "mna", "flows")  # top-level folders installed as cnnpath.*


@dataclass(frozen=True)
class Mutant:
    name: str
    file: str     # repository-relative path
    old: str      # exact snippet, found once in the file
    new: str      # its replacement
    tests: tuple  # pytest node ids that must fail with the mutant
    why: str      # what the bug breaks


LATENT = "tests/mna/test_latent_rules.py"
M = Mutant
MUTANTS = [
    # ---------------------------------------------------------------- latent rows
    M("latent-no-wake-on-neighbour", "mna/latent.py",
      "            rows = self._reading(act, y)\n            self._wake(rows)\n",
      "            rows = self._reading(act, y)\n",
      (f"{LATENT}::test_resting_rows_hold_their_residual",),
      "a row whose neighbour moved stays at rest with a stale residual"),
    M("latent-source-rows-rest", "mna/latent.py",
      "        quiet &= ~self.keep_live[live]\n", "",
      (f"{LATENT}::test_resting_rows_hold_their_residual",),
      "rows fed by a time-varying source may rest"),
    M("latent-rest-threshold", "mna/latent.py",
      "        ok = ac <= SAFETY * self.tau\n", "        ok = ac <= 1e9 * self.tau\n",
      (f"{LATENT}::test_rest_needs_the_margin_below_tau",),
      "rows rest with residuals far above the threshold"),
    M("latent-no-kept-bound", "mna/latent.py",
      "        self.rest_cmax = max(self.rest_cmax, float(ac[ok].max()))\n",
      "        self.rest_cmax = 0.0\n",
      (f"{LATENT}::test_rest_needs_the_margin_below_tau",),
      "the kept |c| bound of the resting rows is dropped: they are never woken by tau"),
    M("latent-guard-floating-caps", "mna/latent.py",
      "        if len(cap.a) and (np.any(cap.b >= 0) or len(np.unique(cap.a)) != len(cap.a)):\n",
      "        if len(cap.a) and len(np.unique(cap.a)) != len(cap.a):\n",
      (f"{LATENT}::test_refused_circuits",),
      "latent rows for a circuit with a capacitor between two nodes"),
    M("latent-trap-history-sign", "mna/jitkernels.py",
      "        return w1 * qa[k] - c1[k]\n", "        return w1 * qa[k] + c1[k]\n",
      (f"{LATENT}::test_trap_and_gear2_as_the_full_computation",),
      "the compiled kernels' history term adds the trapezoidal history current"),
    M("fused-sources-threshold", "mna/jitkernels.py",
      "        if ac > tau:\n", "        if ac > 2.0 * tau:\n",
      ("tests/mna/test_latent.py::test_fused_iteration_bit_for_bit",),
      "the fused pass takes only the front's sources above twice the threshold"),
    M("fused-scale-skipped", "mna/jitkernels.py",
      "        if v > hi or v != v:\n            hi = v\n", "",
      ("tests/mna/test_latent.py::test_fused_iteration_bit_for_bit",),
      "the fused pass gives the sweeps the scale 0 instead of the largest |x|"),
    M("solve-kernel-scale-ignored", "mna/jitkernels.py",
      "    return eps * (hi if hi > scale else scale)  # Python's max(scale, hi)\n",
      "    return eps * hi\n",
      ("tests/mna/test_jit.py::test_grid_same_points",),
      "the compiled solve's accuracy is relative to the update, not to the largest unknown"),
    M("fused-solve-front-count", "mna/jitkernels.py",
      "    if front and ok and count_above(ac, tau, limit) <= limit:\n",
      "    if front and ok and count_above(ac, tau, limit) < limit:\n",
      ("tests/mna/test_jit.py::test_fused_solve_and_update_give_the_numpy_bits",),
      "the fused solve sweeps every row where exactly the front's limit of sources allows a set"),
    M("memo-equal-skips-last", "mna/jitkernels.py",
      "    for i in range(a.shape[0]):\n        if a[i] != b[i]:\n",
      "    for i in range(a.shape[0] - 1):\n        if a[i] != b[i]:\n",
      ("tests/mna/test_jit.py::test_fused_solve_and_update_give_the_numpy_bits",),
      "the memos' compiled comparison misses a change in the last unknown"),
    M("law-diagonal-any-derivative", "mna/system.py",
      "        if formed is None or formed[0] is not der:\n",
      "        if formed is None:\n",
      ("tests/mna/test_jit.py::test_fused_law_and_residual_give_the_numpy_bits",),
      "the B sources' diagonal the fused law formed serves slopes it was not formed from"),
    M("law-memo-holds-the-iterate", "mna/system.py",
      "        self._nl_last = (x, x_copy, (val, ders))\n",
      "        self._nl_last = (x, x, (val, ders))\n",
      ("tests/mna/test_jit.py::test_fused_law_and_residual_give_the_numpy_bits",),
      "the fused law's memo compares an iterate with itself: a change in place repeats"),
    M("rows5-diagonal-order", "mna/jitkernels.py",
      "        s += a1[i] * x1[i]\n        s += a2[i] * x2[i]\n",
      "        s += a2[i] * x2[i]\n        s += a1[i] * x1[i]\n",
      ("tests/mna/test_jit.py::test_diagonal_product_gives_scipys_bits",),
      "the compiled product on 5 diagonals adds a row's products out of diagonal order"),
    M("linear-part-shares-last-matrix", "mna/system.py",
      "                m = DiagonalMatrix(layout, data=like.data.copy())\n",
      "                m = DiagonalMatrix(layout, data=like.data)\n",
      ("tests/mna/test_kernels.py::test_linear_part_from_the_last_one_is_built_afresh",),
      "a new step's matrix overwrites the last step's in place"),
    M("excitation-ignores-wave-values", "mna/system.py",
      "        key = (rows.tobytes(), vals.tobytes(), None if vs is None else vs.tobytes())\n",
      "        key = (rows.tobytes(), None if vs is None else vs.tobytes())\n",
      ("tests/mna/test_dominant.py::test_the_excitation_is_shared_while_its_sources_repeat_their_bits",
       "tests/mna/test_engine_exact.py"),
      "a new source value is missed: the last excitation vector is handed back"),
    # ---------------------------------------------------------------- the front
    M("points-repeat-ignores-steps", "mna/points.py",
      "        key = (method, order, deltas[0], deltas[1])\n",
      "        key = (method, order)\n",
      ("tests/mna/test_engine_exact.py", "tests/mna/test_reference.py"),
      "a repeated point's history is reused after the step changed"),
    M("front-tau-100x", "mna/front.py",
      "    return 0.5 * budget * (1.0 - theta) * (1.0 - rho), log_q\n",
      "    return 50.0 * budget * (1.0 - theta) * (1.0 - rho), log_q\n",
      ("tests/mna/test_front_bound.py",),
      "the source threshold 100 times too large"),
    M("front-reach", "mna/front.py",
      "        act = self._build(big, np.ceil(need).astype(np.int64) - 1 + MARGIN, limit)\n",
      "        act = self._build(big, np.zeros(big.size, np.int64), limit)\n",
      ("tests/mna/test_front.py::test_update_within_half_the_budget", "tests/mna/test_front_bound.py"),
      "the active set is the sources only, without their reach"),
    M("convergence-shortcut-loose", "mna/newton.py",
      "            if float(d.max()) <= self.reltol * lo + self.atol_min:\n",
      "            if float(d.max()) <= self.reltol * float(abs_old.max()) + self.atol_min:\n",
      ("tests/mna/test_shortcuts.py::test_convergence_shortcut_is_the_full_test",),
      "the convergence shortcut bounds the tolerances by the largest |x|: updates pass that fail"),
    M("lte-bound-ignores-negative-differences", "mna/integration.py",
      "    w = max(factor * max(hi, -lo), abstol)\n", "    w = max(factor * hi, abstol)\n",
      ("tests/mna/test_shortcuts.py",),
      "the truncation bound reads only positive divided differences: a step past the LTE's"),
    M("front-refill-spare-stale", "mna/front.py",
      "            self.vals.reshape(-1)[edge] = np.take(blk.flat, self._at.reshape(-1)[edge])\n",
      "",
      ("tests/mna/test_front.py::test_gathered_values_after_refills_equal_a_fresh_gather",),
      "after a refill the gathered rows keep the spare column's old entries"),
    M("front-refresh-spare-stale", "mna/jitkernels.py",
      "        vals[e // m, e % m] = flat[at[e // m, e % m]]\n",
      "        pass\n",
      ("tests/mna/test_front.py::test_gathered_values_after_refills_equal_a_fresh_gather",),
      "after a refill the compiled refresh keeps the spare column's old entries"),
    M("front-kept-test-no-slack", "mna/jitkernels.py",
      "        if not v < f - s:  # (NaN: not sure)\n",
      "        if not v <= f:  # (NaN: not sure)\n",
      ("tests/mna/test_front.py::test_compiled_kept_set_test_decides_as_numpy",),
      "the compiled kept-set test decides at the bound itself, where NumPy's logarithm may "
      "round the other way"),
    M("bounded-update-maxima-kept", "mna/jitkernels.py",
      "    return True, mr if mr > rho_r else rho_r, mb if mb > rho_b else rho_b\n",
      "    return True, rho_r, rho_b\n",
      ("tests/mna/test_jit.py::test_compiled_bounded_row_update_gives_the_numpy_blocks",),
      "the compiled bounded row update does not raise the contraction by the changed rows"),
    M("lte-order2-divisor", "mna/jitkernels.py",
      "        u = (b - c) / s21\n",
      "        u = (b - c) / s10\n",
      ("tests/mna/test_jit.py::test_compiled_truncation_step_gives_the_numpy_step",),
      "the compiled order-2 truncation error divides by the wrong pair of steps"),
    M("front-set-marks-kept", "mna/front.py",
      "        seen[out] = False\n",
      "",
      ("tests/mna/test_front.py", "tests/mna/test_front_bound.py"),
      "the marks that make an active set distinct stay set for the next build"),
    M("front-positions-map-kept", "mna/front.py",
      "        local[col_rows] = _FREE\n",
      "        pass\n",
      ("tests/mna/test_front.py", "tests/mna/test_front_bound.py"),
      "the gathered rows' column map keeps the last build's positions"),
    M("latent-busy-kept", "mna/latent.py",
      "            self._mark(marked, False)\n",
      "            pass\n",
      ("tests/mna/test_latent.py::test_kept_capacitor_sets_match_their_masks",),
      "the rest test's marks of busy capacitors stay set for later points"),
    M("dominant-keeps-old-couplings", "mna/dominant.py",
      "                if jl_data is not self._off_source:\n",
      "                if self._off_source is None:\n",
      ("tests/mna/test_dominant.py::test_a_run_after_the_couplings_change_sweeps_with_the_new_ones",),
      "a new G array (element values changed) is not taken up: the sweeps keep the old couplings"),
    M("front-warm-start-ignored", "mna/dominant.py",
      "            first[:-1] = start[b_rows]\n", "            first[:-1] = 0.0\n",
      ("tests/mna/test_front.py::test_warm_started_front_solve_within_half_the_budget",),
      "a warm-started front solve starts from zero: the kept starts are wasted"),
    M("residual-kernel-diagonal", "mna/jitkernels.py",
      "            if 0 <= j < n:\n                f += data[k, j] * x[j]\n",
      "            if 0 <= j < n and offsets[k] != 0:\n                f += data[k, j] * x[j]\n",
      ("tests/mna/test_latent.py::test_kernels_bit_for_bit",),
      "the compiled latent residual leaves out the matrix diagonal"),
    # ---------------------------------------------------------------- devices
    M("mos-reverse-half-current", "devices/mosfet.py",
      "        return dict(ich=mode * cdrain, d_vgs=d_vgs,",
      "        return dict(ich=np.where(normal, cdrain, -0.5 * cdrain), d_vgs=d_vgs,",
      ("tests/devices/test_mos_reverse.py",),
      "the channel current halved in reverse mode (drain and source swapped)"),
    M("mos-structural-zero-live", "devices/mosfet.py",
      "        zero[k:2 * k, 1:3] = True\n", "        zero[k:2 * k, 0:3] = True\n",
      ("tests/mna/test_mos_stamps.py::test_structural_zeros_are_zero_at_every_load",),
      "the bulk-drain row's drain column marked a structural zero: its conductance is lost"),
    M("mos-scatter-kernel-sign", "mna/stamp_jit.py",
      "        out[slots[j]] += der[take[j]] * -1.0\n", "        out[slots[j]] += der[take[j]]\n",
      ("tests/mna/test_mos_stamps.py::test_scatter_without_structural_zeros_is_the_full_scatter",),
      "the compiled MOS scatter adds the negative rows' entries with the wrong sign"),
    M("mos-memo-ignores-device-state", "devices/mosfet.py",
      "        return a[0] == b[0] and all(x is y or _same_bits(x, y) for x, y in zip(a[1], b[1]))\n",
      "        return a[0] == b[0]\n",
      ("tests/mna/test_newton_memo_mos.py::test_a_call_whose_device_state_changed_is_recomputed",),
      "Newton's memo reuses a MOS call whose transistors' remembered voltages changed"),
    M("mos-memo-keeps-entry-state", "devices/mosfet.py",
      "        self.state0 = dict(zip(_STATE, arrays))\n", "",
      ("tests/mna/test_newton_memo_mos.py::test_a_repeated_call_is_reused_and_leaves_the_state_of_its_run",),
      "a reused MOS call leaves the transistors the state they entered with, not the one its "
      "loads left"),
    M("bfs-table-shared", "netlist/couplings.py",
      "free.tobytes()).copy()\n", "free.tobytes())\n",
      ("tests/netlist/test_maps.py::test_bfs_tables_kept_per_map_and_source_and_never_shared",),
      "a kept BFS table handed out itself: a caller's change reaches the next caller"),
    M("sweep-jobs-cheapest-first", "flows/sweep_run.py",
      "    jobs.sort(key=lambda job: -sum(", "    jobs.sort(key=lambda job: sum(",
      ("tests/flows/test_sweep_order.py::test_jobs_come_dearest_first_and_hold_every_wanted_case_once_beside_the_same_chips",),
      "sweep jobs submitted cheapest first: the last, longest job sets the wall time"),
    M("armed-rest-dropped", "flows/controller.py",
      "                    self.x = rest\n                    return None\n",
      "                    return None\n",
      ("tests/flows/test_controller.py::test_the_ideal_reset_sets_a_corner_biased_chip_at_its_exact_rest",),
      "the ideal reset of a non-uniform chip starts its wave with every cell at its own V_L, "
      "no rest, uncharged"),
    M("armed-rest-any-state", "flows/controller.py",
      "        low = x is not None and bool(np.all(x[self.nodes.ravel()] < peak))\n",
      "        low = x is not None\n",
      ("tests/flows/test_controller.py::test_without_its_dc_rest_the_ideal_reset_simulates_the_arming",),
      "a DC solution with a cell above its law's peak is taken as the armed low-state rest"),
    M("pinned-rhs-always-skipped", "mna/dominant.py",
      "        if not y_p.any():\n", "        if True:\n",
      ("tests/mna/test_mos_stamps.py::test_pinned_rhs_with_the_lines_at_their_values_is_the_full_product",),
      "the program lines' columns left out of the right-hand side even when a line moves"),
    M("sin-amplitude", "devices/sources.py",
      "    return s.vo + s.va * math.sin(freq",
      "    return s.vo + 1.004 * s.va * math.sin(freq",
      ("tests/devices/test_sources_ngspice.py::test_time_points_and_waves_are_ngspices[sin_freq]",),
      "a SIN source's amplitude 0.4 % too large"),
    M("sin-damping", "devices/sources.py",
      "* math.exp(-time * s.theta)\n",
      "* math.exp(-time * s.theta * 1.02)\n",
      ("tests/devices/test_sources_ngspice.py::test_time_points_and_waves_are_ngspices[sin_all]",),
      "a SIN source's damping 2 % too strong"),
    M("mismatch-valley-side", "devices/cell.py",
      "        bad = np.flatnonzero(~((jv < y) & (y < jp)).ravel())\n",
      "        bad = np.flatnonzero(~(y < jp).ravel())\n",
      ("tests/netlist/test_mismatch_valley.py",),
      "a cell whose bias over its J scale is below the valley passes as bistable"),
    # ---------------------------------------------------------------- the map compiler
    M("diagonal-gate-cells", "netlist/compile_map.py",
      "                             corner + w + 1, diag[0].ravel()),\n",
      "                             corner + w, diag[0].ravel()),\n",
      ("tests/netlist/test_diagonal.py::test_diagonal_gates_join_the_corners_of_each_block",),
      "the rd diagonal gates join a cell to the one below it"),
    M("corner-cutting", "netlist/couplings.py",
      "    quad = (a[:-1, :-1], a[:-1, 1:], a[1:, :-1], a[1:, 1:])\n",
      "    quad = (a[:-1, :-1], a[1:, 1:])\n",
      ("tests/netlist/test_diagonal.py::test_no_corner_cutting_and_no_grazing",),
      "a diagonal gate opens from its two ends only: the wave cuts blocked corners"),
    M("wall-image-without-grey", "netlist/couplings.py",
      "        return 0.5 * sum(1.0 / (diag_ron / s[b] + k * grey) for s in (sd, sa))\n",
      "        return 0.5 * sum(1.0 / (diag_ron / s[b]) for s in (sd, sa))\n",
      ("tests/netlist/test_diagonal.py::"
       "test_wall_correction_takes_grey_levels_and_the_diagonals_draws",),
      "a wall's image bridges a grey step along the wall"),
    M("corner-bias-not-written", "netlist/compile_map.py",
      "    elif cells.bias_scale is not None:", "    elif False:",
      ("tests/netlist/test_corners.py::"
       "test_the_netlist_carries_each_cells_bias_and_reads_back_into_the_same_circuit",),
      "the netlist ngspice runs gives every cell I_B, the engine the corner bias"),
    M("corner-bias-without-draw", "netlist/compile_map.py",
      "        ib = spec.ib * d.ib_scale * (1.0 if corner is None else corner)\n",
      "        ib = spec.ib * d.ib_scale\n",
      ("tests/netlist/test_corners.py::test_a_mismatch_draw_multiplies_the_corner_bias",),
      "a mismatched chip loses the corner bias"),
    M("corner-bias-not-reprogrammed", "flows/controller.py",
      "        cells = self.spec.cells(mapdata.free)\n        changed |=",
      "        return changed\n        changed |=",
      ("tests/flows/test_controller.py::test_the_corner_bias_is_reprogrammed_with_the_map",),
      "hardware mode keeps the first map's corner bias when the map changes"),
    M("terrain-capacitance-ignored", "netlist/compile_map.py",
      "    cap = float(spec.params.c_i) * cells.capacitance_factor.ravel()\n",
      "    cap = np.full(h * w, float(spec.params.c_i))\n",
      ("tests/netlist/test_terrain.py::"
       "test_cost_multiplies_2d_travel_time_along_axis_and_diagonal",),
      "the in-memory chip ignores the cost map"),
    M("diagonal-step-cost-unit-length", "netlist/terrain.py",
      "    length = np.hypot(*np.diff(p, axis=0).T)\n",
      "    length = np.ones(len(p) - 1)\n",
      ("tests/netlist/test_terrain.py::test_optimum_is_networkx_dijkstra_on_the_same_weights",
       "tests/netlist/test_terrain.py::test_cli_solve_with_cost_and_8_neighbours_takes_the_lane"),
      "a diagonal step costs as much as an axis step"),
    # ---------------------------------------------------------------- sweeps
    M("sweep-rows-at-the-end", "flows/sweep_run.py",
      "        for batch in as_completed(futures).batches():\n"
      "            rows = []\n"
      "            for f in batch:\n"
      "                got = f.result()\n"
      "                rows.extend(got if isinstance(got, list) else [got])\n"
      "            db.add(rows)\n",
      "        rows_so_far = []\n"
      "        for batch in as_completed(futures).batches():\n"
      "            rows = []\n"
      "            for f in batch:\n"
      "                got = f.result()\n"
      "                rows.extend(got if isinstance(got, list) else [got])\n"
      "            rows_so_far += rows\n"
      "            db.add(rows_so_far if len(rows_so_far) == total else [])\n",
      ("tests/flows/test_sweep.py::test_ctrl_c_keeps_finished_cases_and_a_rerun_completes_them",),
      "the results are written only when every case has finished: an interrupt loses them"),
    M("sweep-resume-reruns-all", "flows/sweep_run.py",
      "    return [c for c in spec.cases() if tuple(c[k] for k in KEY_COLUMNS) not in done]\n",
      "    todo = [c for c in spec.cases() if tuple(c[k] for k in KEY_COLUMNS) not in done]\n"
      "    return list(spec.cases()) if todo else []\n",
      ("tests/flows/test_sweep_resume.py",),
      "a resumed sweep runs every case again, not only the missing ones"),
    # ---------------------------------------------------------------- compiled twins
    M("mos-kernel-saturation-gm", "devices/mos_jit.py",
      "                gm = betap * vgst\n", "                gm = 0.5 * betap * vgst\n",
      ("tests/devices/test_mos_kernels.py::test_load_is_the_numpy_load_bit_for_bit",),
      "the compiled MOS load's saturation transconductance differs from the NumPy load's"),
    M("mos-fused-merged-entry", "devices/mos_jit.py",
      "            f[p] += v * 0.0\n", "            f[p] += v\n",
      ("tests/devices/test_mos_kernels.py::test_fused_stamps_are_the_separate_ones_bit_for_bit",),
      "the load that forms its own residual adds a row that feeds one node both ways (a PMOS "
      "bulk on its source) as if the incidence entries had not merged"),
    M("mos-kept-rows-ignore-threshold", "devices/mos_jit.py",
      "                    _same_bits(kin[i, 6], von) and _same_bits(kin[i, 7], xbs) and \\\n",
      "                    _same_bits(kin[i, 7], xbs) and \\\n",
      ("tests/devices/test_mos_reuse.py::test_a_moved_input_is_evaluated_again_and_the_rest_kept",),
      "the compiled load keeps a transistor's last results though the threshold it reads moved"),
    M("mos-kept-state-not-copied", "devices/mosfet.py",
      "            new, limited = (a.copy() for a in self._kept)\n",
      "            new, limited = np.zeros((4, k)), np.zeros(k, bool)\n",
      ("tests/devices/test_mos_reuse.py::test_a_moved_input_is_evaluated_again_and_the_rest_kept",),
      "the compiled load's kept transistors find zeros, not the last load's state and flags, "
      "where it leaves them"),
    M("mos-fused-jacobian-handed-out-twice", "devices/mosfet.py",
      "        self._fused = f[:3] + (None,)\n", "",
      ("tests/mna/test_mos_stamps.py::test_a_loads_jacobian_formed_again_is_the_same",),
      "the compiled load's Jacobian data, to which the cells' entries are added in place, is "
      "handed out again for the same load: the cells' entries are added twice"),
    M("jacobian-whole-plus-distinct-drops-pair", "mna/system.py",
      "                k.add_distinct(whole, idx, w)\n", "",
      ("tests/mna/test_mos_stamps.py::test_scatter_without_structural_zeros_is_the_full_scatter",),
      "the MOS Jacobian data summed with the cells' diagonal leaves the cells' entries out"),
    M("dominant-take-once-signed-row-sum", "mna/stamp_jit.py",
      "        offsum[off_rows[j]] += abs(v)\n        q = dest[j]\n",
      "        offsum[off_rows[j]] += v\n        q = dest[j]\n",
      ("tests/mna/test_mos_stamps.py::test_compiled_setup_is_the_numpy_setup",),
      "the dominant setup's one pass over the off-diagonal entries sums them with their signs "
      "into the row sums"),
    M("mos-kept-rows-ignore-extrapolation", "devices/mosfet.py",
      "        for a, b in zip(key, kept):\n",
      "        for a, b in list(zip(key, kept))[3:]:\n",
      ("tests/devices/test_mos_reuse.py::test_a_moved_input_is_evaluated_again_and_the_rest_kept",),
      "the NumPy load keeps a transistor's last results though the voltages it limits (a "
      "time point's extrapolation) moved"),
    M("bcompile-power-derivative", "devices/bcompile.py",
      'f = self.let(f"{c} * pwr({a}, {c} - 1.0)")', 'f = self.let(f"{c} * pwr({a}, {c})")',
      ("tests/devices/test_bcompile.py::test_compiled_is_the_tree_walk_bit_for_bit",),
      "a compiled B-source template differentiates a power unlike the tree walk"),
    M("sparse-lu-ordering", "mna/sparse_lu.py",
      'ColPerm="MMD_AT_PLUS_A"', 'ColPerm="COLAMD"',
      ("tests/mna/test_linsolve_exact.py::test_direct_factorisation_is_splus_bit_for_bit",),
      "the direct SuperLU call orders the columns otherwise than splu: other factors"),
    M("refactor-pivot-unchecked", "mna/lu_jit.py",
      "bad = not (abs(pivot) >= rel * big)", "bad = not (abs(pivot) >= 0.0 * big)",
      ("tests/devices/test_mos_refactor.py::test_a_failing_pivot_orders_anew",),
      "the kept pivot order is used with a pivot far below SuperLU's threshold"),
    M("dense-lu-no-fallback", "mna/sparse_lu.py",
      "            except RuntimeError:\n                pass\n",
      "            except RuntimeError:\n                raise\n",
      ("tests/mna/test_linsolve_exact.py::"
       "test_dense_lu_refuses_a_singular_matrix_and_superlu_decides",),
      "an exact zero pivot of the dense LU is taken as a singular matrix, SuperLU not asked"),
    M("accel-env-ignored", "mna/accel.py",
      "    return Accel(*map(_switch, values))\n", "    return Accel()\n",
      ("tests/mna/test_accel.py",),
      "the cached switches ignore what the environment sets"),
    M("numba-blas-check-imports-linalg", "netlist/loadclock.py",
      "        if not _watching:\n            _array_support()\n",
      "        if not _watching:\n",
      ("tests/netlist/test_loadclock.py::"
       "test_numba_starts_without_scipy_linalg_and_it_imports_as_usual_after",),
      "numba's first compile imports the whole of scipy.linalg for its BLAS check again"),
    M("numba-blas-left-in-modules", "netlist/loadclock.py",
      "        if blas is not None and sys.modules.get(BLAS) is blas:\n            del sys.modules[BLAS]\n",
      "        pass\n",
      ("tests/netlist/test_loadclock.py::"
       "test_numba_starts_without_scipy_linalg_and_it_imports_as_usual_after",),
      "cython_blas stays in sys.modules: a later scipy.linalg lacks its cython_blas attribute"),
    # ---------------------------------------------------------------- the suite itself
    M("skipif-loads-kernels", "tests/mna/test_latent.py",
      'NEEDS_NUMBA = pytest.mark.skipif(not jit.enabled() or importlib.util.find_spec("numba") is None,\n',
      "NEEDS_NUMBA = pytest.mark.skipif(jit.kernels() is None,\n",
      ("tests/test_collection_state.py",),
      "a skip condition evaluated at collection loads the kernels for the whole session"),
]


def selected(names):
    """The mutants named in ``names`` (all when empty); an unknown name: one line on stderr,
    exit status 2."""
    if not names:
        return list(MUTANTS)
    by = {m.name: m for m in MUTANTS}
    bad = [n for n in names if n not in by and not any(n in k for k in by)]
    if bad:
        print(f"mutants.py: unknown mutant {', '.join(bad)} (see --list)", file=sys.stderr)
        sys.exit(2)
    return [m for m in MUTANTS if any(n == m.name or n in m.name for n in names)]


def snippet_count(root, m):
    """How many times the mutant's snippet occurs in its file under ``root`` (0: no file)."""
    path = Path(root) / m.file
    if not path.is_file():
        return 0
    return path.read_text().count(m.old)


def _env(copy):
    """The environment of a run in ``copy``. A copy whose compiled kernels were mutated
    (``copy / ".numba"`` exists) has a numba cache of its own: numba checks a cached
    function against its own file only, so a kernel of another file that calls the mutated
    one would load the unmutated machine code."""
    env = dict(os.environ)
    if (copy / ".numba").is_dir():
        env["NUMBA_CACHE_DIR"] = str(copy / ".numba")
    env["PYTHONPATH"] = os.pathsep.join([str(copy)] + ([env["PYTHONPATH"]]
                                                       if env.get("PYTHONPATH") else []))
    env.pop("PYTEST_ADDOPTS", None)
    return env


_CHECK = """import importlib, sys
root = sys.argv[1]
for name in ["cnnpath"] + ["cnnpath." + p for p in sys.argv[2:]]:
    mod = importlib.import_module(name)
    where = list(getattr(mod, "__path__", [])) or [mod.__file__]
    if not where[0].startswith(root):
        sys.exit(f"{name} imported from {where[0]}, not from the copy {root}")
"""


def _module_of(file):
    """The cnnpath module name of a repository file (None: not in the package)."""
    parts = Path(file).with_suffix("").parts
    if parts[0] in PACKAGES:
        return ".".join(parts)
    return None


def _copy(slot):
    if slot.exists():
        shutil.rmtree(slot)
    shutil.copytree(ROOT, slot, ignore=IGNORE)


def _pytest(copy, tests, timeout):
    """(return code, seconds, tail of the output) of pytest on ``tests`` in ``copy``."""
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "--tb=line", "-p", "no:cacheprovider",
           "-o", "addopts=", *tests]
    t0 = time.monotonic()
    try:
        out = subprocess.run(cmd, cwd=copy, env=_env(copy), capture_output=True, text=True,
                             timeout=timeout)
    except subprocess.TimeoutExpired:
        return None, time.monotonic() - t0, "timeout"
    lines = (out.stdout + out.stderr).strip().splitlines()
    why = [x for x in lines if x.startswith(("/", "E ", "FAILED", "ERROR"))][:2]
    return out.returncode, time.monotonic() - t0, "\n".join(why or lines[-2:])


def _imports_from(copy, m):
    """None when cnnpath (and the mutated module) are imported from ``copy``, else why not."""
    mods = [_module_of(m.file)] if _module_of(m.file) else []
    out = subprocess.run([sys.executable, "-c", _CHECK, str(copy), *mods], cwd=copy,
                         env=_env(copy), capture_output=True, text=True)
    return None if out.returncode == 0 else (out.stderr.strip().splitlines() or ["?"])[-1]


def run_one(m, slot, timeout):
    """(status, seconds, detail) of one mutant in the folder ``slot``."""
    t0 = time.monotonic()
    _copy(slot)
    path = slot / m.file
    if snippet_count(slot, m) != 1:
        return "stale", 0.0, f"snippet found {snippet_count(slot, m)} times in {m.file}"
    text = path.read_text()
    if "@njit" in text:  # a compiled kernel: compiled afresh with its callers
        (slot / ".numba").mkdir()
    path.write_text(text.replace(m.old, m.new))
    why = _imports_from(slot, m)
    if why:
        return "broken", time.monotonic() - t0, why
    rc, _, tail = _pytest(slot, m.tests, timeout)
    secs = time.monotonic() - t0
    if rc is None:
        return "killed", secs, "timeout"
    if rc == 0:
        return "survived", secs, tail
    if rc in (1, 2):  # tests failed, or errors at collection
        return "killed", secs, tail
    return "broken", secs, f"pytest exit {rc}: {tail}"


def baseline(muts, slot, timeout):
    """None when the guarding tests of ``muts`` pass on an unchanged copy, else the output."""
    _copy(slot)
    tests = sorted({t for m in muts for t in m.tests})
    rc, secs, tail = _pytest(slot, tests, timeout * 4)
    print(f"baseline  {len(tests)} guards on the unchanged tree: "
          f"{'pass' if rc == 0 else 'FAIL'} ({secs:.0f} s)", flush=True)
    return None if rc == 0 else tail


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--list", action="store_true", help="list the mutants and their guards")
    ap.add_argument("-k", dest="names", action="append", default=[],
                    help="run this mutant (a name or part of one; repeatable)")
    ap.add_argument("--jobs", type=int, default=1, help="mutants run at once (default 1)")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per mutant's tests")
    ap.add_argument("-v", "--verbose", action="store_true",
                    help="print the end of each mutant's test output")
    ap.add_argument("--no-baseline", action="store_true",
                    help="skip the run of the guards on the unchanged tree")
    args = ap.parse_args(argv)
    muts = selected(args.names)
    if args.list:
        for m in muts:
            print(f"{m.name}  {m.file}: {m.why}")
            for t in m.tests:
                print(f"    {t}")
        return 0
    tmp = Path(tempfile.mkdtemp(prefix="cnnpath-mutants-"))
    os.environ.setdefault("NUMBA_CACHE_DIR", str(tmp / "numba"))  # shared by the copies
    try:
        if not args.no_baseline:
            fail = baseline(muts, tmp / "slot0", args.timeout)
            if fail:
                print(fail)
                return 1
        slots = [tmp / f"slot{i}" for i in range(max(1, args.jobs))]
        free, lock = list(slots), threading.Lock()
        counts = {}

        def job(m):
            with lock:
                slot = free.pop()
            try:
                status, secs, detail = run_one(m, slot, args.timeout)
            finally:
                with lock:
                    free.append(slot)
            with lock:
                counts[status] = counts.get(status, 0) + 1
                print(f"{status:9s} {m.name} ({secs:.0f} s)", flush=True)
                if status in ("stale", "broken") or args.verbose:
                    print(textwrap.indent(detail, " " * 10), flush=True)
            return status

        with ThreadPoolExecutor(max_workers=len(slots)) as ex:
            list(ex.map(job, muts))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    line = f"{counts.get('killed', 0)} killed, {counts.get('survived', 0)} survived"
    for extra in ("stale", "broken"):
        if counts.get(extra):
            line += f", {counts[extra]} {extra}"
    print(line)
    return 0 if set(counts) <= {"killed"} else 1


if __name__ == "__main__":
    sys.exit(main())
