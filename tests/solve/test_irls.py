import torch

from suittrack.solve.irls import damped_step, grouped_median, tukey_weights


def test_grouped_median():
    v = torch.tensor([1.0, 5.0, 2.0, 10.0, 3.0, 7.0, 4.0])
    g = torch.tensor([0, 1, 0, 1, 0, 1, 2])
    med = grouped_median(v, g, 4)
    assert med[:3].tolist() == [2.0, 7.0, 4.0] and torch.isnan(med[3])


def test_tukey_rejects_outliers_and_mad_scale():
    g = torch.Generator().manual_seed(0)
    r = torch.randn(2000, generator=g) * 2.0
    r[:100] = 50.0
    w, sigma = tukey_weights(r, torch.zeros(2000, dtype=torch.long), 1)
    assert abs(sigma.item() - 2.0 * 1.06) < 0.3  # MAD of a contaminated normal
    assert (w[:100] == 0).all() and w[100:].mean() > 0.8


def test_damped_step_solves_grouped_least_squares():
    g = torch.Generator().manual_seed(1)
    D, groups = 4, 3
    truth = torch.randn(groups, D, generator=g, dtype=torch.float64)
    J = torch.randn(300, D, generator=g, dtype=torch.float64)
    group = torch.arange(300) % groups
    r = -(J * truth[group]).sum(1)  # residuals vanish at delta = truth
    delta, n = damped_step(J, r, torch.ones(300, dtype=torch.float64), group, groups, damping=0.0, ridge=0.0)
    assert torch.allclose(delta, truth, atol=1e-10) and n.tolist() == [100.0] * 3
    # IRLS with gross outliers still converges to the truth
    r_out = r.clone()
    r_out[::10] += 30.0
    est = torch.zeros(groups, D, dtype=torch.float64)
    for _ in range(10):
        res = r_out + (J * est[group]).sum(1)
        w, _ = tukey_weights(res, group, groups, min_sigma=1e-6)
        step, _ = damped_step(J, res, w, group, groups, damping=0.0, ridge=0.0)
        est = est + step
    assert torch.allclose(est, truth, atol=1e-6)


def test_grouped_median_one_group_is_the_table_median():
    from suittrack.solve.irls import grouped_median

    g = torch.Generator().manual_seed(5)
    for n in (1, 2, 7, 10):
        x = torch.randn(n, generator=g)
        one = grouped_median(x, torch.zeros(n, dtype=torch.long), 1)
        two = grouped_median(
            torch.cat([x, x]), torch.cat([torch.zeros(n, dtype=torch.long), torch.ones(n, dtype=torch.long)]), 2
        )
        assert one.shape == (1,) and torch.equal(one, two[:1]) and torch.equal(one, two[1:])
    assert torch.isnan(grouped_median(torch.zeros(0), torch.zeros(0, dtype=torch.long), 1)).all()
