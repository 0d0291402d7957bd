"""The simulated RL-16's physics: thermal field, bias law, noise and pulse output. No protocol.

Thermal model: a linear network of lumped nodes (housing, monoblock mean, the discharge hot spot,
a convection gradient) driven by chamber air, discharge power and the direction of gravity in the
body; each temperature sensor is a first-order lag behind its own spot on the block. Because the
network is linear, it is stepped exactly on the sample grid (matrix exponential, inputs averaged
over each sample interval), and every noise source draws per sample from its own generator, so
the output does not depend on how `advance` is chunked. `advance` only queues its inputs; the
queue is worked off in one vectorized pass when anything is read (offline runs: ~1e6 samples).

Bias law (Langmuir gas-flow asymmetry): the flow follows the true temperature difference between
the discharge arms and its rate, scaled by the gas viscosity (T^0.7), plus a block-temperature term
with a small curvature and a cathode warm-up transient in operating time. The paper's model (4)
approximates it well but not exactly: the sensors see other spots than the arms, through lags.

Thermal hysteresis: the mirror mounts and the block's bonded joints relax their stress with the
temperature they have travelled, not with time, so the bias carries a memory of the direction the
block last moved. A Duhem-type memory m follows the block mean temperature T with a width w in
degC (dm = (T - m) |dT| / w, rate independent: it holds still while T does), and the bias gains
hysteresis_dph / 2 * (T - m) / w: once the block has moved more than a few w, an up pass reads
hysteresis_dph above a down pass at the same temperature, at any ramp rate and after any soak.

Turn-on to turn-on repeatability (IEEE Std 647): every switch-on draws a bias offset and a scale of
the warm-up amplitude from the unit's own seeded generator, held until the next switch-on, so two
runs after separate switch-ons differ as a real unit's do. With `keep_readings` the unit also keeps
the noise-free side of every sample (true input rate and the bias law without ARW, bias
instability or pulse quantization): the truth a verification can be scored against.

Scale factor (IEEE Std 647): the unit counts the input angle with a relative error of
`sf_error_ppm` at the reference block temperature, plus `sf_tc_ppm_per_c` per degC of the block
mean, plus half of `sf_asymmetry_ppm` for positive inputs and minus half for negative ones, plus a
cubic nonlinearity: the relative error grows as (rate / sf_full_scale_dps)^2, `sf_nonlinearity_ppm`
at full scale (an output term odd in the rate, so it cannot pass for asymmetry). The pulse
counter saturates at the rate frame's i32 (drivers/gyro_frames.PULSES_MAX): pulses beyond it in
one sample are lost, never wrapped.
"""

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal

from drivers.gyro_frames import PULSES_MAX

STATUS_POWERED = 0x01
STATUS_LOCKED = 0x02     # laser locked: samples are valid
STATUS_WARMING = 0x04    # inside the warm-up period after switch-on

_KELVIN = 273.15
_GRID_EPS_S = 1e-9       # s: a sample boundary this close counts as reached
# State vector: housing, block mean, hot spot, convection gradient, sensor T1, sensor T2, housing sensor.
_TH, _TB, _TP, _GC, _S1, _S2, _SH = range(7)
# Inputs averaged over each sample interval: chamber air (degC), discharge power (0/1),
# power x convection factor; the fourth queued channel is the true input rate (deg/h).
_AIR, _POWER, _CONV, _RATE = range(4)


@dataclass(frozen=True)
class GyroParams:
    """Physics of one RL-16 unit; sources and reasoning in config/world_sim.yaml."""

    # thermal network
    housing_tau_s: float = 1200.0          # housing behind chamber air, s
    housing_from_block_tau_s: float = 4800.0  # housing warmed by the block, s
    block_tau_s: float = 2400.0            # block mean behind housing, s
    block_from_source_tau_s: float = 9600.0   # block warmed by the discharge hot spot, s
    source_tau_s: float = 600.0            # hot spot relaxing into the block, s
    source_rise_c: float = 4.0             # hot spot over block mean, steady, powered, degC
    electronics_rise_c: float = 0.75       # housing over air from the electronics, steady, degC
    convection_c: float = 1.0              # gradient along convection_axis when it points up, degC
    convection_tau_s: float = 1200.0       # convection cell settling after a turn, s
    convection_axis: tuple[float, float, float] = (0.5, 0.85, 0.15)  # body frame, normalized
    # where the sensors sit: fraction of (hot spot - block) and (housing - block) at each spot
    t1_source_weight: float = 0.35
    t1_housing_weight: float = 0.05
    t2_source_weight: float = 0.05
    t2_housing_weight: float = 0.15
    t1_tau_s: float = 30.0                 # sensor lags, s
    t2_tau_s: float = 90.0
    housing_sensor_tau_s: float = 20.0
    sensor_noise_c: float = 0.005          # 1-sigma, degC
    sensor_resolution_c: float = 0.01      # degC
    # bias law
    bias_offset_dph: float = 0.05          # null bias at 20 degC, settled, deg/h
    arm_source_weight: float = 0.25        # true arm difference: fraction of (hot spot - block)
    arm_housing_weight: float = 0.08       # ... of (housing - block)
    arm_convection_weight: float = 0.25    # ... of the convection gradient
    flow_dph_per_c: float = 0.06           # Langmuir flow bias per degC arm difference, deg/h
    flow_rate_dph_per_c_per_h: float = 0.02  # per degC/h of arm-difference rate, deg/h
    viscosity_exponent: float = 0.7        # He-Ne viscosity ~ T^0.7
    reference_c: float = 20.0              # degC
    block_dph_per_c: float = 0.003         # mean block temperature, deg/h per degC
    block_dph_per_c2: float = 5e-6         # its curvature, deg/h per degC^2
    warmup_fast_dph: float = 0.3            # cathode/gas clean-up transient after switch-on, deg/h
    warmup_fast_tau_s: float = 900.0
    warmup_slow_dph: float = 0.15
    warmup_slow_tau_s: float = 1800.0
    # design revision (PAPER.md experiment 3): scales every term of the bias that moves with temperature
    # or operating time (gas flow, block temperature, warm-up); the null bias and the noise stay
    design_drift_scale: float = 1.0
    # thermal hysteresis (rate-independent memory of the block's last direction of travel)
    hysteresis_dph: float = 0.004          # bias on an up pass minus a down pass, same temperature, deg/h
    hysteresis_width_c: float = 2.0        # temperature travel over which the memory turns over, degC
    # turn-on to turn-on repeatability, drawn at every switch-on
    turn_on_bias_sigma_dph: float = 0.005  # offset added to the null bias, 1-sigma, deg/h
    turn_on_warmup_sigma: float = 0.10     # relative scale of both warm-up amplitudes, 1-sigma
    # anode-region imbalance (PAPER exp. 2 and 3: current balancing between the discharge arms): the
    # stabilizer's slow drift heats one anode region over the other; a local excess temperature with
    # its own lag that only a sensor at the anode sees, and that adds to the arm difference
    anode_imbalance_c: float = 0.0         # 1-sigma of the settled excess, degC (0: none)
    anode_imbalance_tau_s: float = 3000.0  # correlation time of the current drift, s
    anode_tau_s: float = 300.0             # the anode region's thermal lag, s
    arm_anode_weight: float = 1.0          # fraction of the anode excess in the arm difference
    # noise and output
    arw_deg_per_rt_h: float = 0.003        # angle random walk, deg/sqrt(h)
    instability_sigma_dph: tuple[float, ...] = (0.003, 0.003, 0.003)  # Gauss-Markov terms, deg/h
    instability_tau_s: tuple[float, ...] = (100.0, 1000.0, 10000.0)   # their correlation times, s
    pulse_weight_arcsec: float = 1.0       # angle per output pulse, arcsec
    # scale factor error (IEEE Std 647), relative to the nominal pulse weight, ppm
    sf_error_ppm: float = 0.0              # at reference_c of the block mean (0: the nominal weight)
    sf_tc_ppm_per_c: float = 0.0           # per degC of the block mean off reference_c
    sf_asymmetry_ppm: float = 0.0          # positive minus negative inputs' scale factor
    sf_nonlinearity_ppm: float = 0.0       # cubic term: relative error at sf_full_scale_dps
    sf_full_scale_dps: float = 300.0       # deg/s, where the cubic term reaches sf_nonlinearity_ppm
    lock_time_s: float = 2.0               # ignition to laser lock, s
    warmup_flag_s: float = 600.0           # status shows "warming up" this long, s


@dataclass(frozen=True)
class TurnOnDraw:
    """What one switch-on drew; in force until the unit is switched off."""

    bias_offset_dph: float   # added to the null bias, deg/h
    warmup_scale: float      # multiplies both warm-up amplitudes (1: nominal)


def _floats(values, n: int) -> np.ndarray:
    """A restored state vector: n finite floats."""
    array = np.asarray(values, dtype=np.float64)
    if array.shape != (n,) or not np.isfinite(array).all():
        raise ValueError(f"expected {n} finite numbers, got {values!r}")
    return array


def _network(p: GyroParams) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time linear thermal network dx/dt = A x + B u (1/s)."""
    a = np.zeros((7, 7))
    b = np.zeros((7, 3))

    def couple(node: int, other: int, tau_s: float) -> None:
        a[node, node] -= 1.0 / tau_s
        a[node, other] += 1.0 / tau_s

    a[_TH, _TH] -= 1.0 / p.housing_tau_s
    b[_TH, _AIR] = 1.0 / p.housing_tau_s
    b[_TH, _POWER] = p.electronics_rise_c / p.housing_tau_s
    couple(_TH, _TB, p.housing_from_block_tau_s)
    couple(_TB, _TH, p.block_tau_s)
    couple(_TB, _TP, p.block_from_source_tau_s)
    couple(_TP, _TB, p.source_tau_s)
    b[_TP, _POWER] = p.source_rise_c / p.source_tau_s
    a[_GC, _GC] = -1.0 / p.convection_tau_s
    b[_GC, _CONV] = p.convection_c / p.convection_tau_s
    for sensor, tau, src_w, hous_w, conv in ((_S1, p.t1_tau_s, p.t1_source_weight,
                                              p.t1_housing_weight, 0.5),
                                             (_S2, p.t2_tau_s, p.t2_source_weight,
                                              p.t2_housing_weight, -0.5)):
        spot = np.zeros(7)  # temperature of the sensor's spot as a combination of nodes
        spot[_TB] = 1.0 - src_w - hous_w
        spot[_TP] = src_w
        spot[_TH] = hous_w
        spot[_GC] = conv
        a[sensor] += spot / tau
        a[sensor, sensor] -= 1.0 / tau
    couple(_SH, _TH, p.housing_sensor_tau_s)
    return a, b


class GyroPhysics:
    """One RL-16 with its interface electronics, advanced in bench time by the world."""

    def __init__(self, params: GyroParams, seed: int, serial: str = "RL16-0042",
                 sample_rate_hz: float = 10.0, keep_readings: bool = False):
        if params.hysteresis_width_c <= 0:
            raise ValueError(f"hysteresis_width_c must be > 0 degC, got {params.hysteresis_width_c}")
        self.params = params
        self.serial = serial
        self.sample_rate_hz = float(sample_rate_hz)
        self.pulse_weight_arcsec = params.pulse_weight_arcsec
        self._period_s = 1.0 / self.sample_rate_hz
        self._a, self._b = _network(params)
        self._phi, self._gamma = self._exact_step(self._period_s)
        eigvals, eigvecs = np.linalg.eig(self._phi)
        if np.abs(eigvals.imag).max() > 1e-12:
            raise ValueError("thermal network parameters give an oscillating network")
        self._modes = eigvals.real                   # per-sample decay of each thermal mode
        self._to_nodes = eigvecs.real
        self._to_modes = np.linalg.inv(self._to_nodes)
        self._steady = -np.linalg.solve(self._a, self._b)  # steady state per unit input
        axis = np.asarray(params.convection_axis, float)
        self._convection_axis = axis / np.linalg.norm(axis)
        arm = np.zeros(7)  # true temperature difference between the discharge arms
        arm[_TP] = params.arm_source_weight
        arm[_TH] = params.arm_housing_weight
        arm[_TB] = -params.arm_source_weight - params.arm_housing_weight
        arm[_GC] = params.arm_convection_weight
        self._arm = arm
        # spawned children are fixed by their index: adding the turn-on stream left the others as they were
        arw, instability, sensor, turn_on, imbalance = (np.random.default_rng(s)
                                                        for s in np.random.SeedSequence(seed).spawn(5))
        self._rng_imbalance = imbalance
        self._imbalance_decay = float(np.exp(-self._period_s / params.anode_imbalance_tau_s))
        self._anode_decay = float(np.exp(-self._period_s / params.anode_tau_s))
        self._imbalance = 0.0                       # current drift, as its settled excess, degC
        self._memory_c: float | None = None         # hysteresis memory of the block temperature, degC
        self._anode = 0.0                           # anode-region excess temperature, degC
        self._rng_arw, self._rng_instability, self._rng_sensor = arw, instability, sensor
        self._rng_turn_on = turn_on
        self._turn_on_draws: list[TurnOnDraw] = []
        gm_tau = np.asarray(params.instability_tau_s, float)
        self._gm_decay = np.exp(-self._period_s / gm_tau)
        self._gm_gain = np.asarray(params.instability_sigma_dph, float) * np.sqrt(
            1.0 - self._gm_decay**2)
        self._gm_state = np.zeros(gm_tau.size)     # deg/h
        self._keep_readings = keep_readings
        self.powered = False
        self._x: np.ndarray | None = None          # thermal state, set at the first advance
        self._queue: list[tuple[float, float, float, float]] = []  # (dt, air, convection, rate)
        self._phase_s = 0.0                        # time into the open sample interval, s
        self._open = np.zeros(4)                   # input integrals over the open interval
        self._residual_pulses = 0.0                # angle not yet paid out, pulses (0..1)
        self._intervals = 0                        # sample intervals closed since switch-on
        self._readings = (0.0, 0.0, 0.0)
        self._out: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._truth: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # kept with the readings
        self._nodes: list[tuple[np.ndarray, np.ndarray]] = []   # kept with the readings

    # --- what the interface electronics see -----------------------------------------------
    @property
    def uptime_s(self) -> float:
        self._work_off()
        return self._intervals * self._period_s + self._phase_s if self.powered else 0.0

    @property
    def status(self) -> int:
        if not self.powered:
            return 0
        up = self.uptime_s
        return (STATUS_POWERED | (STATUS_LOCKED if up >= self.params.lock_time_s else 0)
                | (STATUS_WARMING if up < self.params.warmup_flag_s else 0))

    def temperatures(self) -> tuple[float, float, float]:
        """(t1_c, t2_c, housing_c) as the sensors read at the last sample, degC."""
        self._work_off()
        return self._readings

    def thermal_nodes(self) -> np.ndarray | None:
        """(housing, block mean, hot spot degC, convection gradient degC, anode-region excess degC) at
        the last sample boundary; None before the first advance. What the logger's spots are mixed from."""
        self._work_off()
        return None if self._x is None else np.append(self._x[[_TH, _TB, _TP, _GC]], self._anode)

    def take_samples(self) -> tuple[np.ndarray, np.ndarray]:
        """Drain produced samples: (uptime_s at each interval's end, pulses int64)."""
        uptime, pulses, _ = self._drain()
        return uptime, pulses

    def take_readings(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Drain samples with the sensor readings at each (needs keep_readings=True):
        (uptime_s, pulses, readings (n, 3) degC: t1, t2, housing)."""
        if not self._keep_readings:
            raise RuntimeError("made without keep_readings=True: no readings history")
        return self._drain()

    def take_truth(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Drain the noise-free side of the same samples (needs keep_readings=True):
        (uptime_s, true input rate over the interval deg/h, bias as it enters the sample deg/h, with
        no ARW, instability or quantization). Their sum is the unit's noise-free output but for
        the scale factor error (ppm of the input)."""
        if not self._keep_readings:
            raise RuntimeError("made without keep_readings=True: no truth history")
        self._work_off()
        out, self._truth = self._truth, []
        return _joined(out, (np.zeros(0), np.zeros(0), np.zeros(0)))

    def take_nodes(self) -> tuple[np.ndarray, np.ndarray]:
        """Drain the thermal nodes at the same samples (needs keep_readings=True): (uptime_s, nodes
        (n, 5), as thermal_nodes())."""
        if not self._keep_readings:
            raise RuntimeError("made without keep_readings=True: no node history")
        self._work_off()
        out, self._nodes = self._nodes, []
        return _joined(out, (np.zeros(0), np.zeros((0, 5))))

    @property
    def turn_on_draws(self) -> tuple[TurnOnDraw, ...]:
        """Every switch-on's draw so far, oldest first; the last is in force while powered."""
        return tuple(self._turn_on_draws)

    # --- power ---------------------------------------------------------------------------
    def switch_on(self) -> None:
        if not self.powered:
            self._restart_grid()
            self.powered = True
            self._residual_pulses = 0.0
            p = self.params
            bias_z, warmup_z = self._rng_turn_on.standard_normal(2)
            self._turn_on_draws.append(TurnOnDraw(bias_offset_dph=float(p.turn_on_bias_sigma_dph * bias_z),
                                                  warmup_scale=float(1.0 + p.turn_on_warmup_sigma * warmup_z)))

    def switch_off(self) -> None:
        if self.powered:
            self._restart_grid()
            self.powered = False

    # --- state, for a twin restarted in the middle of a run --------------------------------
    def snapshot(self) -> dict:
        """Thermal state, sample grid, carry, noise states and generators as plain values; samples
        produced but not yet drained are not kept (see World.snapshot)."""
        self._work_off()
        return {"powered": self.powered, "x": None if self._x is None else self._x.tolist(),
                "phase_s": self._phase_s, "open": self._open.tolist(),
                "residual_pulses": self._residual_pulses, "intervals": self._intervals,
                "readings": list(self._readings), "gm_state": self._gm_state.tolist(),
                "rng": [g.bit_generator.state for g in self._generators],
                "anode": [self._imbalance, self._anode], "hysteresis_memory_c": self._memory_c,
                "turn_on_draws": [[d.bias_offset_dph, d.warmup_scale] for d in self._turn_on_draws]}

    def restore(self, state: dict) -> None:
        self._queue, self._out = [], []
        self.powered = bool(state["powered"])
        self._x = None if state["x"] is None else _floats(state["x"], 7)
        self._phase_s = float(state["phase_s"])
        self._open = _floats(state["open"], 4)
        self._residual_pulses = float(state["residual_pulses"])
        self._intervals = int(state["intervals"])
        self._readings = tuple(_floats(state["readings"], 3).tolist())
        self._gm_state = _floats(state["gm_state"], self._gm_decay.size)
        # a state saved before the anode imbalance existed has one generator less and no anode excess:
        # its unit had none, so the imbalance starts from rest with its own fresh generator
        earlier = "anode" not in state
        if len(state["rng"]) != len(self._generators) - earlier:
            raise ValueError(f"{len(state['rng'])} generator states for {len(self._generators)} generators")
        for generator, rng_state in zip(self._generators, state["rng"], strict=False):
            generator.bit_generator.state = rng_state
        self._turn_on_draws = [TurnOnDraw(*_floats(d, 2).tolist()) for d in state["turn_on_draws"]]
        self._imbalance, self._anode = _floats(state.get("anode", (0.0, 0.0)), 2).tolist()
        # a state saved before the hysteresis existed: the memory starts at the block's temperature
        memory = state.get("hysteresis_memory_c")
        self._memory_c = None if memory is None else float(_floats([memory], 1)[0])

    @property
    def _generators(self) -> tuple[np.random.Generator, ...]:
        return self._rng_arw, self._rng_instability, self._rng_sensor, self._rng_turn_on, self._rng_imbalance

    # --- physics -------------------------------------------------------------------------
    def advance(self, dt_s: float, *, air_c: float, omega_in_dph: float,
                up_body: np.ndarray) -> None:
        """Move dt_s bench seconds on with inputs held: air (degC), true input rate (deg/h),
        local vertical in the body frame (unit vector). Queued; worked off on the next read."""
        if dt_s < 0:
            raise ValueError(f"dt_s must be >= 0, got {dt_s}")
        if dt_s > 0:
            up = up_body
            convection = (up[0] * self._convection_axis[0] + up[1] * self._convection_axis[1]
                          + up[2] * self._convection_axis[2])
            self._queue.append((dt_s, air_c, float(convection), omega_in_dph))

    def _work_off(self) -> None:
        """Close every sample interval the queued inputs complete, in one vectorized pass."""
        if not self._queue:
            return
        queued = np.array(self._queue)
        self._queue = []
        dt = queued[:, 0]
        power = 1.0 if self.powered else 0.0
        if self._x is None:  # the unit has stood in the chamber long enough to equalize
            self._x = self._steady @ np.array([queued[0, 1], 0.0, 0.0])
        inputs = np.column_stack((queued[:, 1], np.full(dt.size, power),
                                  power * queued[:, 2], queued[:, 3]))
        # Integrals of the piecewise-constant inputs are piecewise linear in time: interpolate
        # them at the sample boundaries (time measured from the open interval's start).
        times = np.concatenate(([0.0], self._phase_s + np.cumsum(dt)))
        integrals = np.vstack((np.zeros(4), self._open + np.cumsum(inputs * dt[:, None], axis=0)))
        if self._phase_s > 0.0:
            times = np.concatenate(([0.0, self._phase_s], times[1:]))
            integrals = np.vstack((np.zeros(4), self._open, integrals[1:]))
        n = int((times[-1] + _GRID_EPS_S) // self._period_s)
        edges = self._period_s * np.arange(n + 1)
        at_edges = np.column_stack([np.interp(edges, times, integrals[:, j]) for j in range(4)])
        self._phase_s = max(0.0, times[-1] - edges[-1])
        self._open = integrals[-1] - at_edges[-1]
        if n > 0:
            per_interval = np.diff(at_edges, axis=0)
            self._close_intervals(per_interval[:, :3] / self._period_s, per_interval[:, _RATE])

    def _close_intervals(self, mean_inputs: np.ndarray, true_angle_arcsec: np.ndarray) -> None:
        """Step the thermal state over whole intervals and emit their samples (deg/h * s = arcsec)."""
        n = true_angle_arcsec.size
        anode = self._anode_excess(n, mean_inputs[:, _POWER])   # (excess degC, its rate degC/s)
        drive = (mean_inputs @ self._gamma.T) @ self._to_modes.T
        start = self._to_modes @ self._x
        modes = np.empty_like(drive)
        for j, decay in enumerate(self._modes):
            modes[:, j] = scipy.signal.lfilter([1.0], [1.0, -decay], drive[:, j],
                                               zi=[decay * start[j]])[0]
        xs = modes @ self._to_nodes.T
        memory = self._hysteresis_memory(self._x[_TB], xs[:, _TB])
        self._x = xs[-1]
        p = self.params
        noisy = xs[:, [_S1, _S2, _SH]] + self._rng_sensor.standard_normal((n, 3)) * p.sensor_noise_c
        readings = np.round(noisy / p.sensor_resolution_c) * p.sensor_resolution_c
        self._readings = tuple(float(v) for v in readings[-1])
        if not self.powered:
            return
        uptime = (self._intervals + 1 + np.arange(n)) * self._period_s
        self._intervals += n
        law_dph = self._bias_dph(xs, mean_inputs, uptime, anode, memory)
        bias = law_dph + self._instability_dph(n)
        sensed = true_angle_arcsec * self._scale_factor(true_angle_arcsec / self._period_s, xs[:, _TB])
        angle = sensed + bias * self._period_s + self._rng_arw.standard_normal(n) * (
            p.arw_deg_per_rt_h * 60.0 * np.sqrt(self._period_s))  # deg/sqrt(h) -> arcsec/sqrt(s)
        locked = uptime > p.lock_time_s + _GRID_EPS_S
        self._emit(uptime[locked], angle[locked], readings[locked])
        if self._keep_readings:
            self._truth.append((uptime[locked], true_angle_arcsec[locked] / self._period_s, law_dph[locked]))
            self._nodes.append((uptime[locked], np.column_stack((xs[:, [_TH, _TB, _TP, _GC]], anode[0]))[locked]))

    def _bias_dph(self, xs: np.ndarray, mean_inputs: np.ndarray, uptime_s: np.ndarray,
                  anode: tuple[np.ndarray, np.ndarray], memory_c: np.ndarray) -> np.ndarray:
        """The physical bias law on the grid with this switch-on's draw, deg/h (no noise terms)."""
        p = self.params
        draw = self._turn_on_draws[-1]
        arm_c = xs @ self._arm + p.arm_anode_weight * anode[0]
        arm_rate_c_per_h = 3600.0 * ((xs @ self._a.T + mean_inputs @ self._b.T) @ self._arm
                                     + p.arm_anode_weight * anode[1])
        block = xs[:, _TB] - p.reference_c
        viscosity = ((xs[:, _TB] + _KELVIN) / (p.reference_c + _KELVIN)) ** p.viscosity_exponent
        flow = (p.flow_dph_per_c * arm_c + p.flow_rate_dph_per_c_per_h * arm_rate_c_per_h) * viscosity
        warmup = draw.warmup_scale * (p.warmup_fast_dph * np.exp(-uptime_s / p.warmup_fast_tau_s)
                                      + p.warmup_slow_dph * np.exp(-uptime_s / p.warmup_slow_tau_s))
        hysteresis = 0.5 * p.hysteresis_dph * (xs[:, _TB] - memory_c) / p.hysteresis_width_c
        drifting = flow + p.block_dph_per_c * block + p.block_dph_per_c2 * block**2 + warmup + hysteresis
        return p.bias_offset_dph + draw.bias_offset_dph + p.design_drift_scale * drifting

    def _scale_factor(self, rate_dph: np.ndarray, block_c: np.ndarray) -> np.ndarray:
        """Counted over true angle per sample: 1 + the scale factor error (see the module docstring)."""
        p = self.params
        error_ppm = (p.sf_error_ppm + p.sf_tc_ppm_per_c * (block_c - p.reference_c)
                     + 0.5 * p.sf_asymmetry_ppm * np.sign(rate_dph)
                     + p.sf_nonlinearity_ppm * (rate_dph / (3600.0 * p.sf_full_scale_dps)) ** 2)
        return 1.0 + 1e-6 * error_ppm

    def _hysteresis_memory(self, start_c: float, block_c: np.ndarray) -> np.ndarray:
        """The memory at each of the next sample boundaries, degC, from the block temperatures there
        and the one before (`start_c`). Exact per sample, m_k = a_k m_(k-1) + (1 - a_k) T_k with
        a_k = exp(-|T_k - T_(k-1)| / w), solved in closed form over pieces of at most 200 w of travel
        (so exp() stays finite); updated whether powered or not (the stress does not need power)."""
        if self._memory_c is None:
            self._memory_c = float(start_c)   # the unit has stood long enough at one temperature
        step = np.abs(np.diff(block_c, prepend=start_c)) / self.params.hysteresis_width_c
        travel = np.cumsum(step)
        out = np.empty_like(block_c)
        m, begin = self._memory_c, 0
        while begin < block_c.size:
            end = int(np.searchsorted(travel, travel[begin] + 200.0, side="right"))
            s = travel[begin:end] - (travel[begin - 1] if begin else 0.0)
            gain = -np.expm1(-step[begin:end]) * np.exp(s)
            out[begin:end] = np.exp(-s) * (m + np.cumsum(gain * block_c[begin:end]))
            m, begin = float(out[end - 1]), end
        self._memory_c = m
        return out

    def _anode_excess(self, n: int, power: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The anode region's excess temperature at the next n sample boundaries, degC: a lag behind
        the (Gauss-Markov) current drift, which heats only while the discharge burns."""
        if self.params.anode_imbalance_c <= 0.0:
            return np.zeros(n), np.zeros(n)
        a = self._imbalance_decay
        w = self._rng_imbalance.standard_normal(n) * self.params.anode_imbalance_c * np.sqrt(1.0 - a * a)
        drift = scipy.signal.lfilter([1.0], [1.0, -a], w, zi=[a * self._imbalance])[0]
        self._imbalance = float(drift[-1])
        b = self._anode_decay
        excess = scipy.signal.lfilter([1.0 - b], [1.0, -b], drift * power, zi=[b * self._anode])[0]
        self._anode = float(excess[-1])
        return excess, (drift * power - excess) / self.params.anode_tau_s

    def _instability_dph(self, n: int) -> np.ndarray:
        """Sum of first-order Gauss-Markov processes, drawn per sample (deg/h)."""
        w = self._rng_instability.standard_normal((n, self._gm_decay.size)) * self._gm_gain
        total = np.zeros(n)
        for j, decay in enumerate(self._gm_decay):
            y = scipy.signal.lfilter([1.0], [1.0, -decay], w[:, j], zi=[decay * self._gm_state[j]])[0]
            self._gm_state[j] = y[-1]
            total += y
        return total

    def _emit(self, uptime_s: np.ndarray, angle_arcsec: np.ndarray, readings: np.ndarray) -> None:
        """Quantize to whole pulses; the fraction carries into the next sample. A count beyond the
        frame's i32 saturates: the excess whole pulses are lost."""
        total = self._residual_pulses + np.cumsum(angle_arcsec) / self.pulse_weight_arcsec
        paid = np.floor(total)
        if paid.size:
            self._residual_pulses = float(total[-1] - paid[-1])
        pulses = np.clip(np.diff(paid, prepend=0.0), -PULSES_MAX, PULSES_MAX).astype(np.int64)
        self._out.append((uptime_s, pulses, readings if self._keep_readings else readings[:0]))

    def _drain(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        self._work_off()
        out, self._out = self._out, []
        return _joined(out, (np.zeros(0), np.zeros(0, np.int64), np.zeros((0, 3))))

    def _exact_step(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(Phi, Gamma) of x' = Phi x + Gamma u for inputs held over dt_s."""
        phi = scipy.linalg.expm(self._a * dt_s)
        gamma = np.linalg.solve(self._a, (phi - np.eye(7)) @ self._b)
        return phi, gamma

    def _restart_grid(self) -> None:
        """Close the open partial interval exactly and start a new grid at this instant."""
        self._work_off()
        if self._x is not None and self._phase_s > 0.0:
            phi, gamma = self._exact_step(self._phase_s)
            self._x = phi @ self._x + gamma @ (self._open[:3] / self._phase_s)
        self._phase_s = 0.0
        self._open = np.zeros(4)
        self._intervals = 0


def _joined(chunks: list[tuple[np.ndarray, ...]], empty: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """Chunks of parallel arrays joined per array; `empty` when there are none."""
    if not chunks:
        return empty
    return tuple(np.concatenate(parts) for parts in zip(*chunks, strict=True))
