"""Time the plants of issue 11 against today's H on the same model, in the same run.

Prints, at 1000 frequencies: base motion (6) -> payload motion (6) against the default
payload wrench -> base wrench H (the target is a ratio <= 1.5), a 24 x 24 plant of every
input against a 6 x 6 one, and ``FrequencyResponse.to_frd()`` against
``control.frequency_response`` of the same ``StateSpace``, and the 12 x 12 plant (payload
wrench and base motion to base wrench and payload motion) against its own kernel: the
pole basis and one matrix product of the plant's size (issue 25: target <= 1.2), in
interleaved rounds.

Run: ``OPENBLAS_NUM_THREADS=1 python benchmarks/bench_plants.py``
"""

import time

import numpy as np

from timing import best_of


def main():
    import control

    import hexlin
    from hexlin.studies.planar_joint import table5_joint

    table5 = hexlin.preset("hexapod2")
    table5 = type(table5)(payload=table5.payload, name="hexapod2-table5",
                          links=[type(link)(pin=link.pin, direction=link.direction,
                                            strut=link.strut, bc=link.bc, joint=table5_joint())
                                 for link in table5.links])
    f = np.logspace(-1, 3, 1000)
    for label, description in (("hexapod2 pin-slider", hexlin.preset("hexapod2")),
                                ("hexapod3 pin-pin", hexlin.preset("hexapod3").with_bc("pin-pin")),
                                ("hexapod2 Table 5 joint", table5)):
        model = hexlin.linearize(description)
        model.transfer_matrix(f)  # the eigendecomposition is cached per model
        t_default = best_of(lambda: model.transfer_matrix(f))
        t_base = best_of(lambda: model.transfer_matrix(f, inputs="base_motion",
                                                       outputs="payload_motion"))
        every = dict(inputs=["payload_wrench", "base_motion", "strut_force"],
                     outputs=["base_wrench", "payload_motion", "strut_force_sensor",
                              "strut_elongation"])
        t_all = best_of(lambda: model.transfer_matrix(f, **every))
        print(f"{label}: at 1000 frequencies, default 6x6 H {t_default * 1e3:.2f} ms; "
              f"base_motion -> payload_motion {t_base * 1e3:.2f} ms "
              f"(ratio {t_base / t_default:.2f}); 24 x 18 plant {t_all * 1e3:.2f} ms")
        ins = ["payload_wrench", "strut_force", "base_acceleration"]
        outs = ["base_wrench", "payload_motion", "strut_force_sensor"]
        sys = model.state_space(inputs=["payload_wrench", "strut_force", "base_motion"],
                                outputs=outs)
        t_frd = best_of(lambda: model.transfer_matrix(f, inputs=ins, outputs=outs).to_frd())
        t_ctrl = best_of(lambda: control.frequency_response(sys, 2 * np.pi * f), 3)
        print(f"{label}: 18 x 18 plant: transfer_matrix(...).to_frd() {t_frd * 1e3:.2f} ms, "
              f"control.frequency_response {t_ctrl * 1e3:.1f} ms "
              f"(ratio {t_ctrl / t_frd:.0f}x)")
        plant_against_kernel(label, model, f)


def plant_against_kernel(label, model, f):
    """The 12 x 12 plant against the least any modal evaluation of it does: the basis
    ``1 / (s - poles), 1, s, s^2`` at every frequency and one product with a
    (poles + 3) x 144 coefficient matrix. The basis is built as the plant builds its own
    (the fractions in place, one power of s a column), so the kernel does no work the
    plant does not."""
    twelve = dict(inputs=["payload_wrench", "base_motion"],
                  outputs=["base_wrench", "payload_motion"])
    poles = np.linalg.eigvals(model.state_space_matrices()[0])
    n = len(poles)
    s = 2j * np.pi * f
    coefs = np.random.default_rng(0).standard_normal((n + 3, 144)) + 0j

    def kernel():
        basis = np.empty((len(s), n + 3), complex)
        fractions = basis[:, :n]
        np.subtract(s[:, None], poles, out=fractions)
        np.divide(1.0, fractions, out=fractions)
        for k in range(3):
            basis[:, n + k] = s ** k
        return basis @ coefs

    def plant():
        return model.transfer_matrix(f, **twelve)

    plant()
    clocks = {"wall": time.perf_counter, "CPU": time.process_time}
    rounds = {(name, clock): [] for name in ("plant", "kernel") for clock in clocks}
    for _ in range(10):  # interleaved rounds: the machine's load hits both alike
        for clock, timer in clocks.items():
            for name, function in (("plant", plant), ("kernel", kernel)):
                rounds[name, clock].append(best_of(function, 5, timer))
    figures = []
    for clock in clocks:
        plant_t, kernel_t = (np.array(rounds[name, clock]) for name in ("plant", "kernel"))
        figures.append(f"{clock} time {plant_t.min() * 1e3:.2f} ms against "
                       f"{kernel_t.min() * 1e3:.2f} ms: ratio {plant_t.min() / kernel_t.min():.2f}"
                       f" (median of the rounds' ratios {np.median(plant_t / kernel_t):.2f})")
    print(f"{label}: 12 x 12 plant at {len(f)} frequencies against its kernel (basis and one "
          f"product), target <= 1.2: " + "; ".join(figures))


if __name__ == "__main__":
    main()
