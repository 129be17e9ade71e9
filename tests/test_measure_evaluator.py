"""The MeasureEvaluator in isolation: FixValue on its inputs, Eval on its outputs."""

import numpy as np

from systems import measures as m
from systems.measure_evaluator import MEASURE_NAMES, MeasureEvaluator
from tests.conftest import random_configurations


def test_outputs_are_the_measures(arm):
    _, kin = arm
    rng = np.random.default_rng(5)
    for w_beta in (None, 50.0):
        dut = MeasureEvaluator(kin, w_alpha=200.0, w_beta=w_beta, formulation="velocity")
        context = dut.CreateDefaultContext()
        for q in random_configurations(kin, 5, seed=6):
            R_WC, _ = np.linalg.qr(rng.normal(size=(3, 3)))
            R_WC *= np.sign(np.linalg.det(R_WC))
            p_WC = rng.normal(size=3)
            dut.GetInputPort("position").FixValue(context, q)
            dut.GetInputPort("p_WC").FixValue(context, p_WC)
            dut.GetInputPort("R_WC").FixValue(context, R_WC.flatten(order="F"))
            out = dict(zip(MEASURE_NAMES, dut.GetOutputPort("measures").Eval(context), strict=True))
            r = kin.evaluate(q)
            x_C, z_C = R_WC[:, 0], R_WC[:, 2]
            cos_phi = m.principal_angle_cosine(r.J_t, r.J_w)
            wb = m.computed_weight(200.0, cos_phi) if w_beta is None else w_beta
            expected = {
                "eta0": m.manipulability(r.J),
                "eta1_norm": np.linalg.norm(r.p_WT - p_WC),
                "eta2": m.orientation_measure(r.R_WT[:, 2], z_C),
                "alpha_x": m.velocity_transmission_ratio(r.J_t, x_C),
                "beta_z": m.velocity_transmission_ratio(r.J_w, z_C),
                "gamma_x": m.force_transmission_ratio(r.J_t, x_C),
                "gamma_z": m.force_transmission_ratio(r.J_w, z_C),
                "cos_phi": cos_phi,
                "w_beta_over_w_alpha": 1.0 - cos_phi,
                "eta3": m.task_measure(r.J, x_C, z_C, 200.0, wb, "velocity"),
            }
            for name, value in expected.items():
                np.testing.assert_allclose(out[name], value, rtol=1e-12, atol=1e-15, err_msg=name)
            np.testing.assert_array_equal(dut.GetOutputPort("p_WT").Eval(context), r.p_WT)
