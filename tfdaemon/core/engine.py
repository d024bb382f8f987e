"""The engine: four wheel observers and their fault rules. No clock, no I/O.

``Engine.on_inputs(WheelInputs)`` takes one decoded frame, ``Engine.tick(now_s)``
checks staleness; both return the :class:`FaultEvent` list of state changes.
The daemon, the demo and replay all drive this same object; only the source
of ``WheelInputs`` and the sinks of the events differ.

Time handling (``t_s`` is the frame timestamp, from one monotonic source):

* ``dt = t - t_last`` of that wheel's previous speed sample drives the observer.
* ``dt == 0`` (a repeated timestamp): the sample is counted as ``time_repeat``
  and ignored, so a duplicated frame cannot count twice towards a debounce.
* ``dt < 0`` by less than ``resync_gap_s`` (reordering): counted as
  ``time_backwards`` and ignored.
* ``|dt| > resync_gap_s`` (a gap forwards, e.g. hours, or the time base jumped
  backwards): the observer's x_hat restarts from the measurement, theta_hat and
  the alarms are kept, and that sample's residual is not judged
  (``time_resync``).

Torque is held from its latest frame (zero-order hold); until the first torque
sample of a wheel it is 0 N m.

Excitation is measured, not estimated: a wheel is excited while it slips against
the others, ``|r (omega_ref - omega_i)| >= excitation_min_slip_m_s`` with
``omega_ref`` the wheel's reference speed: the median of the latest speeds of the live
wheels (each normalised by its speed factor in the curve the car is in, "Curves"
below), and in a vehicle event (below) the wheel nearest the vehicle's speed, the
fastest while the car brakes (the wheel torques sum > 0) and the slowest while it
drives. A braked wheel turns no faster than the car, a driven one no slower, and ABS
and TCS cycle the wheels out of phase, so one of them is always near the car's speed
(the reference an ABS controller uses); the median of two slipping and two rolling
wheels is half a slip off. Against it the rolling rear wheels of an ABS stop "slipped"
against their torque and their theta_hat ran to the projection bound (0.2 on wet
roads, theta 2.5): four of the five false alarms of seed 20261221's 103 fault-free
hours were rule 2 on those wheels. But no wheel is the car's speed when all four slip
at once (in a snow stop with both front wheels locked the fastest wheel was 7 m/s
below the car), nor while a wheel released from its ABS cycle spins up past the car
for a few samples (0.16 m/s above it, which made a rolling wheel "slip" 0.5 m/s and
read half its grip: the one false alarm of 178 fault-free hours). So after an event's
first sample its reference moves only at a rate the four wheels' measured friction
allows the car, ``vdot = g mean(mu_meas) / k`` (eq. 4 summed over the wheels) for any
torque-map scale k the torque check accepts, give or take 0.1 g (``_newton_ref``).
Without a torque signal the median stays. With
fewer than three live wheels the observer's own ``vr_hat`` stands in. The paper's
model is a quarter car (eq. 4, ``m vdot = 4 F``): when the wheels carry different
friction (brake balance, a driven axle, ABS on every wheel) each observer sees a
vehicle deceleration its model cannot explain, as a bias in ``vr_hat`` and the
residual. So:

* only an excited wheel adapts theta_hat and is judged by rules 1 and 2;
* when ``common_mode_wheels`` or more wheels slipped within the last
  ``common_mode_hold_s``, at once or in turn, none is judged (a vehicle-level
  event, not one tire; they still adapt): ABS/TCS cycle the wheels out of phase,
  so during a stop one wheel at a time slips alone;
* a lone-slip episode opens when a wheel starts slipping alone; it is *confirmed*
  ``lone_slip_min_s`` later unless a common-mode slip came first, which *vetoes* it
  (pulling away, the first wheel of an ABS stop). Rule 1 holds the samples of an
  unconfirmed episode and judges them, in order, on confirmation, so the wait delays
  an alarm by ``lone_slip_min_s`` and loses no sample (``lone_slips`` counts both
  outcomes);
* rule 2 judges theta_hat while the wheel slips alone and for ``excitation_hold_s``
  after, unless a vehicle event began in between: the observers still adapt then, and
  against the quarter-car model's errors a theta_hat can run to its projection bound
  within a few ABS cycles;
* the breakaway test (not in the paper): at its confirmation a lone slip reads the
  theta the wheel broke away at, ``theta_brk = mu_s / max |x1_meas|`` over the last
  ``breakaway_window_s`` (the bristle friction the observer measures through the
  wheel equation; ``|x1| <= mu_s / theta`` is the LuGre bristle bound, reached at
  breakaway). If ``theta_brk - theta_hat < breakaway_dtheta_min`` (theta_hat as the
  slip began), the wheel lost no grip it was believed to have: it reached its own
  limit on a road theta_hat was somewhat wrong about, which a LuGre wheel amplifies
  into a residual of tens of rad/s. Rule 1 does not judge that slip
  (``lone_slips["grip_consistent"]``, its held samples are dropped); the wheel still
  adapts. A jump fault is a step of theta: the slip it causes reads a theta above
  theta_hat by about the step. Every slip is read this way, in vehicle events too
  (``breakaway_theta``, ``breakaway_t_s``), and a lone slip must also read at least
  ``breakaway_dtheta_min + breakaway_drift_per_s * (t - t_ref)`` above the wheel's
  reference, its last reading that was no such step: theta_hat lags the road (it
  learns only while the wheel slips), and within the paper's disturbance model
  (``|theta_dot| <= tau``) a wheel unseen for a minute may meet a road that changed
  meanwhile; a jump is a step beyond that.
  Without a torque signal ``x1_meas`` is only the wheel's inertia share (near 0, so
  ``theta_brk`` is huge) and every slip is judged;
* the breakaway step (not in the paper): ``breakaway_step_readings`` readings in a row
  that are such steps against the wheel's reference raise JUMP_FAULT (``Rule.JUMP``,
  the fault class; ``step_alarms`` counts them apart from rule 1). It needs no lone
  slip: in an ABS stop every wheel breaks away in every cycle, so this judges the
  wheels exactly where rule 1 cannot, each against its own grip of the cycles before.
  One step raises at once if it was read in a confirmed lone slip (the way a tire
  fault shows; ``breakaway_step_at_once_lone``), or if it is large against the
  reference and the mate's reading: ``breakaway_step_at_once_dtheta`` (1.5) or
  ``breakaway_step_at_once_ratio`` (0.5) of the value it is measured from, whichever
  is less (a reading's error is relative: healthy single steps at the end of ABS
  stops were 23-29 % of their reference, a high theta's). Either way only if the
  slip it read went the way the wheel's torque pushes it (a braked wheel slower than
  the reference speed, a driven one faster) at some sample before the reading. A slip
  against the torque is no breakaway but the reference speed's error (measured, with
  the median as the reference in vehicle events: such a reading, 4.06 against a
  reference of 2.61, 53 %, was the one false alarm of 200 fault-free hours with the
  ratio 0.5 and without this test; the event reference leaves the median's error to
  lone slips, e.g. an outer wheel in a curve). Such a step still counts: a second in
  a row raises.
  A step counts only if the axle mate's latest reading was no step: a wheel that
  loses grip disturbs its mate's readings too (measured: a healthy rear wheel read 1.5
  high in three ABS cycles next to a faulty mate that read 2-2.4 high), and both rear
  wheels stepping together (0.8 and 1.0 in a wet stop) is the axle, not a tire; and
  only if the wheel reads ``breakaway_dtheta_min`` less grip than its mate's latest
  reading too (a healthy rear wheel whose reference was one low reading, 3.3 on snow,
  read 4.3-4.4 like its mate for 1.4 s). Both steps must also exceed the two
  readings' relative error: a reading is ``theta (1 + e)`` with ``|e| <=
  slide_error`` (0.1), so two of one theta lie within ``(1 + e) / (1 - e)`` of each
  other, and a step counts only beyond ``2 e / (1 - e)`` (22 %) of the reading it is
  measured from (:meth:`_step_size`; it exceeds 0.75 above theta 3.4, on snow). A
  reading between ``breakaway_dtheta_min`` and that is within the error of a step: it
  neither counts, nor breaks the row, nor becomes the reference (measured: healthy
  ABS readings on snow scatter 0.93-1.20 of theta, 1 % and 99 %; 4.69 and 4.77
  against a reference of 3.91, true 4.03, were a false alarm of seed 20261223).
  A step of less grip is measured from the least grip of the wheel's references of
  the last ``common_mode_hold_s``, each aged by the drift allowance, not from the
  last one alone: they are readings of one road within ``tau`` of each other, and
  over several ABS cycles a wheel's readings wander by their error (FL of drive
  none-119.1 of tuning seed 20261229 read 4.40 and 4.31, then 3.81 three times, then
  4.83 and 4.77, true theta 4.02: two steps in a row against the last reference, the
  false alarm of that 200-hour run; the evaluation reports the readings' measured
  error; the breakaway test of a lone slip likewise). The gain test keeps the last
  reference.
  Nor does a reading beyond that error (and drift) but short of
  ``breakaway_dtheta_min``: no road changes so fast, and it is not the grip the wheel
  is known to have. A drop of grip reads as a staircase (the breakaway window's peak
  friction from before the drop fades out over ``breakaway_window_s``): FR of drive
  jump-first-50 of tuning seed 20261228 read 1.12, 1.65, 2.30, 3.33 after a jump of
  2.3 in an ABS stop, and with each stair the reference the step never counted.
  The road under a wheel is a function of where it is: a patch of ice or the start of
  a split road passes under a side's front wheel first and under its rear wheel one
  ``wheelbase`` later, a tire fault is on one wheel. So a rear wheel's step of less
  grip, or its reading above the band (the breakaway band below), does not count
  (``road_readings``; it neither counts, nor breaks the row, nor becomes the
  reference) when the front wheel of its side read, within the two readings' error,
  the same grip, itself a step against the rear wheel's reference or above the band,
  where the rear wheel is now: the distance covered (the reference speed integrated)
  less the wheelbase, within the ``v breakaway_window_s`` a reading spans plus
  ``ROAD_SPOT_M`` (:meth:`_road_ahead`;
  measured: RR of a braking drive over a patch of theta 4.1 on a wet road, 2.75,
  read 3.97 and 3.99 0.2 s after FR read 4.09 and 4.11 there, a false alarm before).
  A front wheel's step is not tested this way: that would wait for its rear wheel;
* the breakaway band (not in the paper; rule 2 on the readings):
  ``breakaway_band_readings`` readings of a wheel in a row at least
  ``breakaway_dtheta_min`` above the band (``theta_bar + dtheta_max``) raise
  SHIFT_FAULT (``Rule.SHIFT``; ``band_alarms`` counts them apart from rule 2). A shift
  drifts faster than ``tau`` but by less than a step between two readings, so each
  reading becomes the reference and the step never counts; and in ABS stops rule 2
  judges nothing. A reading counts only against a recent reading of the axle mate
  (within ``common_mode_hold_s``) that was inside that limit and at least
  ``breakaway_dtheta_min`` below it: a wheel rolling free while the others slip
  carries no friction and reads high, the wheels of an axle alike. Without a recent
  mate reading, a reading of a confirmed lone slip that went the way the wheel's
  torque pushes it counts: that wheel carried its friction, and the road under the
  rolling others is not the one it read (rule 2 judges theta_hat in the same slips;
  a driven rear wheel read 5.8-6.1 in ten lone slips and was left to rule 2, 4.6 s
  after its theta left the band: drive shift-4 of tuning seed 20261228);
* the step the other way (``breakaway_gain_readings``): a reading that shows more grip
  than the reference by ``breakaway_step_at_once_dtheta`` (1.5) plus drift, against
  a recent mate reading, taken after that reference, that shows as much less grip and
  no gain of its own, raises JUMP_FAULT too (a jump
  *down* in theta; ``step_alarms``). A gain that does not count becomes the reference;
* a reading is judged against the mate's: while the mate slips and has not been read
  yet (at most ``lone_slip_min_s``), the reading waits for it. Both wheels of an axle
  that break away together are read in the same sample, one first, and that one
  would be compared with the mate's reading of the cycle before;
* a reading above ``breakaway_theta_max`` (12, a peak friction below mu_s / 12) is no
  grip reading: an ABS release, or no torque signal. It is not the projection bound
  ``theta_max``: a tire that loses grip on snow reads 5.5-6.5;
* the slide test (not in the paper; "The first slip" below) judges a lone slip at
  that slip, against what the wheel carried while it rolled;
* a speed sample whose torque is older than ``TORQUE_STALE_PERIODS`` (1.5) torque
  periods (torque frames lost) measures no friction (``torque_stale_samples``): the
  brake torque held over an ABS release adds to the wheel's re-acceleration and reads
  as grip it does not have;
* while a wheel slips its observer integrates with ``slip_substep_s`` steps;
* rule 1 uses the residual against the axle mate's (``differential_residual``),
  so a bias both wheels of an axle share cancels;
* below ``min_speed_m_s`` nothing is judged.

The first slip
--------------
What each sample proves about a wheel's theta, from the LuGre bristle (eq. 1) and the
friction ``x1_meas`` the observer measures through the wheel equation:

* **rolling** (``|s| < excitation_min_slip_m_s``, ``s = r (omega_ref - omega)``,
  and neither wheel of its axle slipped within ``common_mode_hold_s``): the bristle
  bound ``|x1| <= mu_s / theta`` is invariant, so ``theta <= mu_s / |x1_meas|``.
  (Between slips ABS and TCS modulate the torque at 10-40 kN m/s, so a torque sample
  a millisecond off its speed sample moves ``x1_meas`` by several per cent: on tuning
  seed 2 a healthy wheel's bound from between its own ABS cycles was 8 % below its
  true theta, and it read 1.14 times it; those samples are not used. Slip control
  on the other axle modulates neither torque of this one: a rear wheel that rolled
  carrying 0.71 while ABS cycled the front wheels proved theta <= 1.27, and before
  its axle counted alone the bound was 3.33, from before the stop; its theta then
  jumped from 1.0 to 3.4, it slid at that bound and was missed: drive
  jump-first-209 of tuning seed 20261228.)
  The tightest such bound, ``theta_roll`` carried at ``t_roll``, ages with the paper's
  disturbance bound ``|theta_dot| <= tau``:

      theta(t) <= U(t) = theta_roll + tau (t - t_roll)

* **sliding** (``|s|`` at least the threshold, the friction opposing the slip,
  ``s x1_meas < 0``): the bristle settles within ``g / (theta sigma0 |vr|)``
  (10-40 ms at 0.5 m/s for the car) to ``|x1| = g(vr) / theta``, so the slip reads

      theta_s = g(|s|) / |x1_meas|,   g(v) = mu_c + (mu_s - mu_c) exp(-sqrt(|v| / v_s))

  (the reference speed stands in for the vehicle's, so ``|s|`` is ``|vr|``; g moves
  by 7 % between 0.5 and 3 m/s, so that error is small). The exact inversion of eq. (1)
  with the measured ``zdot`` gave the same decisions on the tuning drives, so the
  steady-state reading is used.

A healthy wheel that slips has reached its own limit: it carried ``mu_s / theta`` just
before, so ``theta_s <= U`` within the reading's error. A wheel whose grip dropped
slides below the friction it carried moments before: ``theta_s > U``. The **slide
test**: ``jump_trigger_samples`` sliding readings in a row, outside vehicle events,
above ``(1 + slide_error) U`` mark the lone slip, and a marked lone slip raises
JUMP_FAULT when it is confirmed (``lone_slip_min_s``; no other wheel slipped within
``common_mode_hold_s``: the road under an axle makes both of its wheels slip). The
bristle holds its force at ``vr = 0`` (``zdot = vr - ...``), so the breakaway reading
``mu_s / max |x1|`` of a jump under a steady demand equals the rolling bound, and the
loss shows only in the sliding friction: without this test such a jump is caught at
the wheel's second slip. Measured on tuning seeds (ABS variety): the first lone slips
of the identifiable jumps read ``theta_s / U`` of 1.1-2.7 (seed 1, 120 first-slip
drives); healthy wheels driven past their grip alone at most 0.998 (seed 2, 300
``limit`` drives, 2883 lone slips); in vehicle events healthy slips read up to 1.23
(ABS on snow), so the test judges lone slips only.

A tire fault shows exactly as one wheel slipping against the others.

Curves
------
In a curve the wheels roll on paths of different lengths: at a junction turn (9 m
radius, 5 m/s) the outer front wheel turns 1.13 times the rear axle centre's speed and
the inner rear one 0.91 times, so against the median of the four the outer front wheel
"slipped" 0.55 m/s, above the excitation threshold, and its grip reading (a high
theta: it carried little friction) stepped against its reference. Each wheel is
therefore compared with its own reference speed, ``k_i`` times the median of the
normalised speeds ``omega_k / k_k`` (and the event reference, the fastest or slowest
of them), with the speed factors ``k_i`` of :mod:`tfdaemon.core.kinematics` for the
curve the wheel speeds show: the side ratio ``u = kappa b / 2`` is read once per frame
from each axle at half ``min_speed_m_s`` or more, bounded by a road car's cornering
(1.2 g, a 3 m radius). A curve moves both axles' readings alike and a slip only its own
axle's, so ``u`` is the two readings' mean where it explains all four wheels (their
speeds over its factors within ``CURVE_AGREE_SLIP`` of the excitation threshold of each
other, whatever the slips say: a wrong curve makes rolling wheels "slip"; in an ABS
stop on snow the two axles' readings agreed now and then while the front axle slipped,
which read 13-80 m "curves" on a straight road and one false alarm of seed 20261227);
the reading of the one axle whose wheels both roll (neither slipped within
``common_mode_hold_s``) while the
other's do not (a driven axle spinning in a turn); and held otherwise: while the
readings disagree with both axles rolling (a slip growing on one wheel: choosing the
reading nearer the last followed a TCS slip onset on a straight highway to an 80 m
"curve", against which the rolling wheels slipped and the curve was never read again;
two false alarms of fresh seed 20261226), and while neither rolls (an ABS stop in a
bend). A reading further from the last than a driver can steer in the time since (0.5
1/(m s) of curvature) is a slip starting on the axle read, not a curve. On a straight
road ``u`` is the wheel speeds' noise: on the real RAV4 highway log (0.3 % rms per
wheel) it moved the references by 0.03 m/s at the 95th percentile against the
yaw-rate sensor's curve, 0.13 at the most. ``track_m`` and
``wheelbase_m`` are the vehicle's (config ``vehicle``).

Rolling radius
--------------
A tire 1 % smaller than the others turns 1 % faster: 0.36 m/s at 130 km/h, most of the
excitation threshold before any slip, and it biases the curve read by half as much on
its axle. Every speed sample is therefore taken in units of its wheel's own rolling
radius, ``omega_i radius_scale_i`` (``radius_scale`` the wheel's radius over the
four's geometric mean), before anything else sees it: the curve read, the references,
the slips, the observer (whose slip ``v - r omega`` is then the tire's). The radii are
learnt by :func:`tfdaemon.core.kinematics.radius_update` once per frame of all four
wheels while the car cruises: every wheel live and rolling (none slipped within
``common_mode_hold_s``), none braked or driven beyond ``RADIUS_TORQUE_MU`` (0.1) of its
friction's worth, at 40 km/h or more; an exponential mean over 60 s of cruising
(``radius_learned_s`` counts them), kept in the state file (``radius_log`` per wheel)
and dropped for a wheel with a new tire. A frozen-signal test compares the samples as
they came. Until the radii are learnt (a first drive, a new tire) the excitation
threshold grows by what they may still explain,
:func:`~tfdaemon.core.kinematics.radius_uncertainty` times the reference speed (1.5 %
at first: 0.45 m/s at 30 m/s; 0.3 % after 4 min of cruising).

Wheel-speed sensors
-------------------
A wheel can only be judged from a speed that is the wheel's. A broken sensor or
harness reads 0, a gateway can repeat a stale value, a wrong signal can read another
scale; each would look like a wheel slipping alone, the signature of a tire fault.
A sample of wheel ``i`` is **implausible** when the median of the other wheels
(live, not STALE, not in SENSOR_FAULT; at least two of them; in a vehicle event the one
nearest the car's speed, as for the reference speed: two driven wheels spinning would
put the median at their speed) moves at ``min_speed_m_s`` or more and

* the wheel reads more than ``SENSOR_RATIO_MAX`` (0.5) of that median off it (a
  reading of 0 is one), or
* it has read exactly the same value for ``common_mode_hold_s`` or longer, while both
  that median and the reference moved by ``excitation_min_slip_m_s`` or more since (a
  frozen signal: a turning wheel's reading changes with the car's speed; over a few
  samples it may repeat while other wheels' slips move the median),

and the wheel's torque does not explain it: a wheel slower than the others that was
braked, or a faster one that was driven, within the last ``common_mode_hold_s`` (locked
or spinning, or on its way back after an ABS or TCS release; in a vehicle event braked
or driven either way, as the others' speeds then are no measure of which way it slips),
by at least ``SENSOR_SLIP_MU_MIN`` of friction's worth, or a wheel whose reading moved
towards the others' since its last other value (the road turns it back), is a slip,
which is what the rules judge, and such a sample says nothing of the sensor either way
(a dead sensor reads 0 while the car brakes too: it neither enters nor leaves
SENSOR_FAULT on such samples; it is found once the brake has been off that long).
Curves do not explain 50 %: at a passenger car's full lock (outer front wheel on a
5.5 m radius, 2.7 m wheelbase, 1.55 m track) the inner rear wheel turns 0.68 times the
median of the other three, the outer front 1.30 times. Below ``min_speed_m_s``, or with
fewer than two other wheels to compare with, a sample says nothing either way.

From its first implausible sample on, the wheel neither adapts theta_hat nor is judged
(nor carries the slide test's rolling bound or the torque check), so nothing it learns
from a broken signal reaches the state file. After ``sensor_fault_s`` of implausible
samples in a row it is in SENSOR_FAULT (not a tire fault, not latched, shown below
JUMP_FAULT and SHIFT_FAULT): its observer is held at its measurement and it is left
out of the other wheels' reference speed. It leaves the state after ``sensor_fault_s``
of plausible samples in a row. Its axle mate adapts but is not judged meanwhile: with
one wheel of an axle blind, a slip of the driven axle (pulling away) shows as the other
wheel slipping alone, and rule 1's differential residual has no mate. While fewer than
three wheels are left to compare, no wheel adapts or is judged: there is no reference
speed.
"""

from __future__ import annotations

import math
from collections import Counter
from typing import Any, Final

from .kinematics import (
    RADIUS_LEARN_MIN_SPEED_M_S,
    RADIUS_LEARN_TAU_S,
    RADIUS_LOG_MAX,
    RADIUS_TORQUE_MU,
    radius_uncertainty,
    radius_update,
    side_ratio_front,
    side_ratio_max,
    side_ratio_rate_max,
    side_ratio_rear,
    speed_factors,
)
from .observer import AT_REST_HOLD_MU, ObserverModel, WheelObserver
from .params import GRAVITY_M_S2, RuleParams, ThetaBand
from .rules import WheelRules
from .types import WHEELS, Rule, WheelInputs, WheelState, is_number

OMEGA_MAX_RAD_S: Final = 1000.0
"""Largest wheel speed accepted [rad/s] (1000 rad/s is 1080 km/h on a 0.3 m wheel)."""

TORQUE_MAX_NM: Final = 100_000.0
"""Largest wheel torque accepted [N m] (a car brake gives a few thousand)."""

TORQUE_MU_MAX: Final = 1.5
"""A rolling wheel whose torque implies more friction than this (``|x1_meas|``, the
friction measured through the wheel equation) has a torque mapping with a wrong scale:
no road and tire carry 1.5 g (the torque check, counters only)."""

TORQUE_WINDOW_S: Final = 0.5
"""The torque check compares the wheels' mean measured friction with the vehicle's
acceleration over windows this long in which every wheel rolled [s]."""

TORQUE_MIN_ACCEL_G: Final = 0.1
"""... windows with less acceleration than this [g] carry no evidence of the scale (rolling
resistance and drag, 0.01-0.04 g, would be most of it)."""

SENSOR_RATIO_MAX: Final = 0.5
"""A wheel reading more than this fraction of the other wheels' median off it, with
no torque that explains it, is implausible (module doc, "Wheel-speed sensors"): beyond
what a passenger car's full lock gives (-32 % / +30 %)."""

SENSOR_SLIP_MU_MIN: Final = AT_REST_HOLD_MU
"""... unless its torque pushes it that way with at least this much friction's worth
(``|T|`` against ``r Fn``): a wheel locks or spins only under a torque beyond the
friction it rolls on, about 0.05 on polished ice; a brake's drag does not lock it.
The observer's bound of the brake torque that can hold a wheel at rest (0.05), one
physical bound for both."""

TORQUE_GAP_S: Final = 1.0
"""Torque sample intervals up to this long [s] give the torque's sample period; longer
ones are gaps (a bus off, a signal that stopped), not its rate."""

ROAD_SPOT_M: Final = 1.0
"""How far apart two readings [m] may lie beyond the distance the car covers in a
reading's window and still be of one spot of the road (_road_ahead): the distance
is the reference speed integrated, a few per cent off in a stop, over a wheelbase."""

TORQUE_STALE_PERIODS: Final = 1.5
"""A speed sample whose wheel's latest torque sample is older than this many torque
periods lost torque frames: the friction of that interval is unknown (a torque held
over two lost frames of an ABS release put a mu of 0.7 into a snow stop's reading).
Not less: torque and speed frames of one period arrive in either order (their jitter),
so a torque one period old is no loss. The interval that ends at the first lost frame
still takes the held torque (at most half the torque's change over a period)."""

CURVE_AGREE_SLIP: Final = 0.25
"""A curve read from both axles is the car's when the two readings set the references
within this fraction of ``excitation_min_slip_m_s`` of each other (``|u_f - u_r| v``)
and the four wheels' speeds over its factors lie within it too: a curve moves both
alike and explains every wheel, a slip moves one axle (module doc, "Curves")."""

TORQUE_FIT_MIN_WINDOWS: Final = 10
"""The torque check judges a fit (driving or braking) from this many windows on (5 s of
at least 0.1 g)."""

TORQUE_SLOPE_OK: Final = (0.5, 2.0)
"""A fit slope inside this range is a plausible torque mapping: drag, grade and the
share of torque the mapping leaves out move it by tens of per cent; a wrong unit
(percent for N m, engine for wheel torque, a gear ratio) or sign lies outside."""

NEWTON_SLACK_G: Final = 0.1
"""How far [g] the car's acceleration may lie beyond what its wheels' measured friction
imposes, within the torque check's plausible scale (``vdot = g mean(mu_meas) / k``, k
in TORQUE_SLOPE_OK; the paper's eq. 4 summed over the four wheels), for reasons the
torques do not show: grades up to 8 %, drag and rolling resistance (0.01-0.04 g). The
reference speed in a vehicle event, _newton_ref."""

PENDING_MAX_SAMPLES: Final = 1000
"""An unconfirmed lone slip holds at most this many rule-1 samples, then counts as
confirmed (10 s at 100 Hz; it bounds memory for any sample rate)."""


class FaultEvent:
    """A wheel changed state (read-only; a native struct when built with mypyc).

    Attributes:
        t_s: the timestamp of the sample (or tick) that changed it [s].
        wheel: index 0..3 (see :data:`WHEELS`).
        old, new: the states before and after.
        rule: the rule that raised the alarm when ``new`` is a fault, else NONE.
        theta_hat, residual_rad_s: the wheel's estimate and residual at that moment.
        raised_by: when ``new`` is a fault, what raised its alarm (a name of
            :data:`~tfdaemon.core.raisers.RAISERS`: rule 1 or 2, or a breakaway test),
            else "".
        value, threshold: the quantity ``raised_by`` compared with its threshold when
            it raised the alarm, and that threshold (NaN when not a fault, or unknown).
    """

    __slots__ = ("new", "old", "raised_by", "residual_rad_s", "rule", "t_s", "theta_hat",
                 "threshold", "value", "wheel")

    def __init__(
        self,
        t_s: float,
        wheel: int,
        old: WheelState,
        new: WheelState,
        rule: Rule,
        theta_hat: float,
        residual_rad_s: float,
        raised_by: str = "",
        value: float = math.nan,
        threshold: float = math.nan,
    ) -> None:
        self.t_s: Final = t_s
        self.wheel: Final = wheel
        self.old: Final = old
        self.new: Final = new
        self.rule: Final = rule
        self.theta_hat: Final = theta_hat
        self.residual_rad_s: Final = residual_rad_s
        self.raised_by: Final = raised_by
        self.value: Final = value
        self.threshold: Final = threshold

    @property
    def wheel_name(self) -> str:
        return WHEELS[self.wheel]

    def _key(self) -> tuple[object, ...]:
        return (self.t_s, self.wheel, self.old, self.new, self.rule, self.theta_hat,
                self.residual_rad_s, self.raised_by, self.value, self.threshold)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, FaultEvent) and self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __repr__(self) -> str:
        return (
            f"FaultEvent(t_s={self.t_s!r}, wheel={self.wheel!r}, old={self.old!r}, "
            f"new={self.new!r}, rule={self.rule!r}, theta_hat={self.theta_hat!r}, "
            f"residual_rad_s={self.residual_rad_s!r}, raised_by={self.raised_by!r}, "
            f"value={self.value!r}, threshold={self.threshold!r})"
        )


def _push_recent(at: list[float], values: list[float], now: float, span: float,
                 value: float) -> None:
    """Append ``value`` at ``now`` to the parallel lists ``at``/``values`` (in the order
    they were pushed), first dropping from their head the entries not within
    ``[now - span, now]`` (older, or from after ``now``: the time base or the distance
    restarted)."""
    k = 0
    while k < len(at) and not (at[k] <= now and now - at[k] <= span):
        k += 1
    if k:
        del at[:k]
        del values[:k]
    at.append(now)
    values.append(value)


class WheelSnapshot:
    """One wheel's view for metrics and displays (read-only)."""

    __slots__ = (
        "band_alarms", "breakaway_theta", "grip_bounds", "grip_consistent", "judged_s",
        "last_sample_s", "residual_rad_s", "road_readings", "rule", "samples", "sensor_faults",
        "slip_m_s", "state", "step_alarms", "theta_hat", "x1_meas",
    )

    def __init__(
        self,
        state: WheelState,
        rule: Rule,
        theta_hat: float,
        residual_rad_s: float,
        slip_m_s: float,
        samples: int,
        last_sample_s: float | None,
        x1_meas: float = 0.0,
        grip_bounds: int = 0,
        grip_consistent: int = 0,
        breakaway_theta: float = math.inf,
        step_alarms: int = 0,
        band_alarms: int = 0,
        judged_s: float = 0.0,
        sensor_faults: int = 0,
        road_readings: int = 0,
    ) -> None:
        self.state: Final = state
        self.rule: Final = rule
        self.theta_hat: Final = theta_hat
        self.residual_rad_s: Final = residual_rad_s
        self.slip_m_s: Final = slip_m_s
        self.samples: Final = samples
        self.last_sample_s: Final = last_sample_s
        self.x1_meas: Final = x1_meas  # measured bristle friction (rolling-grip bound)
        self.grip_bounds: Final = grip_bounds  # times the bound lowered theta_hat
        self.grip_consistent: Final = grip_consistent  # lone slips the breakaway test passed
        self.breakaway_theta: Final = breakaway_theta  # last slip's reading (inf: none)
        self.step_alarms: Final = step_alarms  # jump alarms raised by the breakaway step
        self.band_alarms: Final = band_alarms  # shift alarms raised by the breakaway band
        self.judged_s: Final = judged_s  # seconds the rules could judge the wheel
        self.sensor_faults: Final = sensor_faults  # times it entered SENSOR_FAULT
        self.road_readings: Final = road_readings  # readings the front wheel read first


class Engine:
    """Per-wheel observers plus rules 1 and 2.

    Args:
        model: the discretised observer (gains included).
        band: theta_bar, dtheta_max and the disturbance bounds.
        rules: thresholds, debounce, latching, gating, staleness.
        theta0: the initial theta_hat (default theta_bar); a restored state wins.
        resync_gap_s: a sample gap longer than this restarts x_hat (see module doc).
    """

    def __init__(
        self,
        model: ObserverModel,
        band: ThetaBand,
        rules: RuleParams,
        *,
        theta0: float | None = None,
        resync_gap_s: float = 0.5,
        track_m: float = 1.55,
        wheelbase_m: float = 2.7,
    ) -> None:
        if not (track_m > 0.0 and wheelbase_m > 0.0 and math.isfinite(track_m)
                and math.isfinite(wheelbase_m)):
            raise ValueError(f"track_m and wheelbase_m must be > 0, got {track_m!r}, "
                             f"{wheelbase_m!r}")
        self.model = model
        self.band = band
        self.rule_params = rules
        self.theta0 = band.theta_bar if theta0 is None else theta0
        self.resync_gap_s = resync_gap_s
        self.observers: list[WheelObserver | None] = [None] * len(WHEELS)
        self.rules = [WheelRules(rules, band) for _ in WHEELS]
        self.torque_nm = [0.0] * len(WHEELS)
        # when each wheel's torque was last sampled, and its sample period (a running
        # mean of the intervals under TORQUE_GAP_S; 0: not known yet): a speed sample
        # whose torque is older than TORQUE_STALE_PERIODS periods lost torque frames
        self._torque_t = [-math.inf] * len(WHEELS)
        self._torque_dt = [0.0] * len(WHEELS)
        # each wheel's torque as evidence of what pushes it, for this frame [N m]
        # (_update_torque_acting)
        self._tq_act = [0.0] * len(WHEELS)
        #: per wheel, speed samples whose torque was stale (no friction measured)
        self.torque_stale_samples = [0] * len(WHEELS)
        # Curves (tfdaemon.core.kinematics): the side ratio u = kappa b / 2 the wheel
        # speeds last showed, and each wheel's speed factor k_i for it
        self._track_m = float(track_m)
        self._wheelbase_m = float(wheelbase_m)
        # the distance the car has covered [m] (the reference speed integrated over the
        # samples' time) and when it was last moved: where a grip reading was read
        self._odo_m = 0.0
        self._odo_t = -math.inf
        self._v_m_s = 0.0  # the reference speed of the latest sample [m/s]
        # the reference speed [rad/s at the rear axle centre] and its time, from which
        # the next one in a vehicle event is predicted (_newton_ref)
        self._vn_ref = 0.0
        self._vn_t = -math.inf
        self._vn_event = False  # whether it was an event's (the median's is no base)
        # the front wheels' recent grip readings (distance, theta), for the rear wheel
        # of their side that reaches the same spot a wheelbase later (_road_ahead)
        self._front_odo: list[list[float]] = [[], []]
        self._front_th: list[list[float]] = [[], []]
        #: per wheel, readings (steps of less grip, readings above the band) not
        #: counted because the front wheel of the same side read that grip at the same
        #: spot (the road, not the tire)
        self.road_readings = [0] * len(WHEELS)
        self._lam = float(wheelbase_m) / float(track_m)
        #: the side ratio of the curve the car is in (kappa track / 2; > 0 turning left)
        self.side_ratio = 0.0
        self._kin = [1.0, 1.0, 1.0, 1.0]
        self._u_rate = side_ratio_rate_max(self._track_m)  # its fastest change [1/s]
        self._curve_t = -math.inf  # when it was last read
        #: the largest lateral acceleration of a curve read, v^2 |kappa| [m/s^2] (a
        #: check of track_m and of the speed mapping: a road car stays below 1.2 g)
        self.lateral_max_m_s2 = 0.0
        self.t_last: list[float | None] = [None] * len(WHEELS)
        #: per wheel, the latest speed in units of its own rolling radius [rad/s]: the
        #: sample times ``radius_scale`` (module doc, "Rolling radius")
        self.omega_last: list[float | None] = [None] * len(WHEELS)
        self._omega_raw = [math.nan] * len(WHEELS)  # the latest sample as it came
        # Rolling radius (tfdaemon.core.kinematics): each wheel's log radius against the
        # four's geometric mean, learnt while cruising, and exp of it
        self._radius_c = [0.0, 0.0, 0.0, 0.0]
        #: per wheel, its rolling radius over the four's geometric mean (learnt)
        self.radius_scale = [1.0, 1.0, 1.0, 1.0]
        self._radius_t = -math.inf  # the last frame the learner looked at
        #: the seconds of cruising the rolling radii were learnt from
        self.radius_learned_s = 0.0
        # what of a wheel's speed its radius may still explain (relative; kinematics)
        self._radius_unc = radius_uncertainty(0.0)
        self._radius_torque_nm = 0.0  # set with _slip_torque_nm
        self.common_mode = False
        self.learned_s = [0.0] * len(WHEELS)
        #: per wheel, coverage [s]: the time it slipped above rules.min_speed_m_s
        #: (excited, lone or in a vehicle event), and the time rules 1 and 2 could judge
        #: it (slipping alone, or within excitation_hold_s after): "healthy" is only
        #: said of judged time. Intervals count up to 0.1 s each (a gap is no coverage).
        self.excited_s = [0.0] * len(WHEELS)
        self.judged_s = [0.0] * len(WHEELS)
        self.slip_measured_m_s = [0.0] * len(WHEELS)
        self.samples = [0] * len(WHEELS)
        self.alarms: Counter[tuple[int, Rule]] = Counter()
        self.anomalies: Counter[str] = Counter()
        self._state = [WheelState.INIT] * len(WHEELS)
        self._theta_restored: list[float | None] = [None] * len(WHEELS)
        # the rule parameters of the per-sample path, read once (plain attributes)
        self._slip_thr_m_s = float(rules.excitation_min_slip_m_s)
        self._min_speed_m_s = float(rules.min_speed_m_s)
        self._common_mode_wheels = int(rules.common_mode_wheels)
        self._differential = bool(rules.differential_residual)
        self._arm_learning_s = float(rules.arm_learning_s)
        self._common_hold_s = float(rules.common_mode_hold_s)
        self._lone_min_s = float(rules.lone_slip_min_s)
        self._last_slip_s = [-math.inf] * len(WHEELS)  # per wheel, its last measured slip
        self._alone_since: list[float | None] = [None] * len(WHEELS)  # lone slip began
        # rule-1 samples of an unconfirmed lone slip: times and judged residuals
        self._pending_t: list[list[float]] = [[] for _ in WHEELS]
        self._pending_r: list[list[float]] = [[] for _ in WHEELS]
        self._episode_confirmed = [False] * len(WHEELS)
        self.lone_slips: Counter[str] = Counter()  # "confirmed" / "vetoed" / "grip_consistent"
        # the breakaway test: whether rule 1 judges the episode, theta_hat when it
        # opened, and the largest |x1_meas| of the last breakaway_window_s (two buckets)
        self._breakaway_dtheta = float(rules.breakaway_dtheta_min)
        # a reading's relative error (slide_error, e): two readings of one theta lie
        # within a factor (1 + e) / (1 - e) of each other, so a step of less grip must
        # be 2 e / (1 - e) of the reading it is measured from, at least
        e = float(rules.slide_error)
        self._step_rel = 2.0 * e / (1.0 - e) if 0.0 < e < 1.0 else 0.0
        self._bucket_s = 0.5 * float(rules.breakaway_window_s)
        self._window_s = float(rules.breakaway_window_s)
        #: per wheel, theta_hat when its current (or last) lone slip began
        self.slip_theta_hat = [self.theta0] * len(WHEELS)
        self._episode_judged = [True] * len(WHEELS)
        self._x1_peak = [0.0] * len(WHEELS)  # this bucket
        self._x1_peak_prev = [0.0] * len(WHEELS)  # the bucket before
        self._x1_bucket_t = [-math.inf] * len(WHEELS)  # when this bucket began
        self._drift_per_s = float(rules.breakaway_drift_per_s)
        self._reading_max = float(rules.breakaway_theta_max)  # above it: no grip reading
        # every slip, lone or in a vehicle event, is read once, lone_slip_min_s after
        # it began: when it began (None: not slipping) and whether it has been read
        self._slip_since: list[float | None] = [None] * len(WHEELS)
        self._slip_read = [False] * len(WHEELS)
        # whether the current slip went the way the wheel's torque pushes it (a braked
        # wheel slower than the reference speed, a driven one faster) at some sample
        # before it was read, and that of the wheel's last reading: a step raises at
        # once only on such a reading (_judge_reading)
        self._slip_along = [False] * len(WHEELS)
        self._read_along = [False] * len(WHEELS)
        #: per wheel, the theta its last slip (lone or in a vehicle event) showed at
        #: breakaway, ``mu_s / max |x1_meas|`` over the window (inf: no reading, or no
        #: friction measured), and when it was read (-inf: never)
        self.breakaway_theta = [math.inf] * len(WHEELS)
        self.breakaway_t_s = [-math.inf] * len(WHEELS)
        # the reference of the next lone slip: the last reading that was no step of
        # grip beyond drift, and its time (a step does not move it)
        self._grip_ref = [math.inf] * len(WHEELS)
        self._grip_ref_t = [-math.inf] * len(WHEELS)
        # and the references of the last common_mode_hold_s, for a step of less grip:
        # it must read beyond the least grip any of them read (readings of one road
        # wander by their error over several ABS cycles; _ref_change)
        self._ref_hold_s = float(rules.common_mode_hold_s)
        self._ref_hist_t: list[list[float]] = [[] for _ in WHEELS]
        self._ref_hist_th: list[list[float]] = [[] for _ in WHEELS]
        # the breakaway step alarm: readings in a row that were steps, per wheel
        self._step_n = int(rules.breakaway_step_readings)
        self._step_run = [0] * len(WHEELS)
        self._step_at_once = float(rules.breakaway_step_at_once_dtheta)
        self._step_at_once_ratio = float(rules.breakaway_step_at_once_ratio)
        self._step_at_once_lone = bool(rules.breakaway_step_at_once_lone)
        #: per wheel, the jump alarms raised by the breakaway step (not rule 1)
        self.step_alarms = [0] * len(WHEELS)
        # the breakaway band alarm: readings in a row out of the normal band, per wheel
        self._band_n = int(rules.breakaway_band_readings)
        self._band_run = [0] * len(WHEELS)
        self._band_out = band.theta_bar + band.dtheta_max + self._breakaway_dtheta
        # ... and of more grip (a step the other way), per wheel
        self._gain_n = int(rules.breakaway_gain_readings)
        self._gain_run = [0] * len(WHEELS)
        # a grip reading waiting for the mate's slip to be read
        self._read_waits = [False] * len(WHEELS)
        #: per wheel, the shift alarms raised by the breakaway band (not rule 2)
        self.band_alarms = [0] * len(WHEELS)
        #: per wheel, the lone slips rule 1 did not judge (the breakaway test)
        self.grip_consistent = [0] * len(WHEELS)
        # The slide test (module doc, "The first slip"): the rolling bound, the tightest
        # mu_s / |x1_meas| of the wheel's rolling samples (theta <= it then) and when,
        # aged by the paper's tau; the sliding readings' window, the last
        # jump_trigger_samples - 1 ratios of g(|s|) / |x1_meas| to the aged bound
        self._tau_per_s = float(band.tau_per_s)
        e = float(rules.slide_error)
        self._slide_limit = 1.0 + e if e > 0.0 else math.inf  # 0: off
        self._slide_n = max(1, int(rules.jump_trigger_samples))
        #: per wheel, the rolling bound on theta (inf: none) and when it was carried
        self.roll_bound_theta = [math.inf] * len(WHEELS)
        self.roll_bound_t_s = [-math.inf] * len(WHEELS)
        self._slide_win: list[list[float]] = [[] for _ in WHEELS]
        self._slide_hit = [False] * len(WHEELS)  # the test passed in this lone slip
        self._slide_hit_ratio = [0.0] * len(WHEELS)
        #: per wheel, the latest sliding reading g(|s|) / |x1_meas| (inf: none yet)
        self.slide_theta = [math.inf] * len(WHEELS)
        #: per wheel, the largest ratio of jump_trigger_samples sliding readings in a
        #: row to the aged rolling bound, in slips outside vehicle events (the healthy
        #: spread of the reading on fault-free drives; tfdaemon evaluate reports it)
        self.slide_ratio_max = [0.0] * len(WHEELS)
        #: per wheel, the jump alarms raised by the slide test (not rule 1)
        self.slide_alarms = [0] * len(WHEELS)
        #: The torque check (counters only; no rule reads them): per wheel, the samples
        #: it rolled with no wheel slipping within common_mode_hold_s, those in which its
        #: torque implied more than TORQUE_MU_MAX of friction, and the largest implied.
        self.torque_rolling = [0] * len(WHEELS)
        self.torque_implausible = [0] * len(WHEELS)
        self.torque_mu_max = [0.0] * len(WHEELS)
        #: ... and the fit of the mean measured friction of the wheels (y) against the
        #: vehicle's acceleration in g (x) over quiet windows, [driving, braking]: n,
        #: sum x y, sum x x (slope 1 for a torque mapping of the right scale and sign)
        self.torque_fit_n = [0, 0]
        self.torque_fit_sxy = [0.0, 0.0]
        self.torque_fit_sxx = [0.0, 0.0]
        self._tw_t0 = math.nan  # the window's start, its reference speed, friction sum
        self._tw_v0 = 0.0
        self._tw_sum = 0.0
        self._tw_n = 0
        # Wheel-speed plausibility (module doc, "Wheel-speed sensors"): whether the
        # latest sample was implausible, whether the wheel is in SENSOR_FAULT, when the
        # run of samples that disagree with that began (nan: none), and the value the
        # wheel last changed to with the others' median then
        self._sensor_s = float(rules.sensor_fault_s)  # 0: off
        # the smallest torque that can lock or spin a wheel [N m] (u = u_per_torque T,
        # mu = -u J / (r^2 Fn): the observer's wheel equation)
        mu_per_nm = abs(model.u_per_torque * model.inv_alpha_minus_g)
        self._slip_torque_nm = SENSOR_SLIP_MU_MIN / mu_per_nm if mu_per_nm > 0 else 0.0
        self._radius_torque_nm = RADIUS_TORQUE_MU / mu_per_nm if mu_per_nm > 0 else 0.0
        # whether the car brakes (1) or drives (-1): the sign of the wheels' torque sum
        # when it last was at least that torque (0: no such torque yet)
        self._torque_sign = 0.0
        self._implausible = [False] * len(WHEELS)
        self.sensor_bad = [False] * len(WHEELS)
        self._n_sensor_bad = 0
        self._sensor_run_t = [math.nan] * len(WHEELS)
        self._held_omega = [math.nan] * len(WHEELS)
        self._held_ref = [math.nan] * len(WHEELS)
        self._held_t = [math.nan] * len(WHEELS)
        self._held_med = [math.nan] * len(WHEELS)
        #: per wheel, the times it entered SENSOR_FAULT and the seconds it spent in it
        self.sensor_faults = [0] * len(WHEELS)
        self.sensor_fault_time_s = [0.0] * len(WHEELS)
        # per wheel, when its torque last could lock it (braking) or spin it (driving)
        self._braked_t = [-math.inf] * len(WHEELS)
        self._driven_t = [-math.inf] * len(WHEELS)
        #: per wheel, its implausible samples (held: neither adapted nor judged)
        self.sensor_held_samples = [0] * len(WHEELS)
        # per wheel and rule (indexed by Rule), what raised its alarm last (a RAISERS
        # name), the quantity it compared and its threshold (see raised_by())
        self._raised_by: list[list[str]] = [["", "", ""] for _ in WHEELS]
        self._raised_value: list[list[float]] = [[math.nan] * 3 for _ in WHEELS]
        self._raised_limit: list[list[float]] = [[math.nan] * 3 for _ in WHEELS]
        #: when a list, every residual rule 1 judges is appended as (wheel, t_s, judged
        #: residual) -- for calibration; None (the default) costs one test per sample
        self.judged_sink: list[tuple[int, float, float]] | None = None

    # -- inputs --------------------------------------------------------------

    def on_inputs(self, inp: WheelInputs) -> list[FaultEvent]:
        """Feed one decoded frame; returns the state changes it caused.

        Values outside the physical range (``|omega| > OMEGA_MAX_RAD_S``,
        ``|T| > TORQUE_MAX_NM``, non-finite numbers or times) are counted in
        ``anomalies`` and ignored: the codec rejects out-of-range signals already, this
        is the engine's own guard for any other source.
        """
        t = inp.t_s
        # (``x - x == 0.0`` is False exactly for inf and NaN; ``abs(x) <= LIMIT`` is
        # False for both too: no call per value on the hot path.)
        if not ((isinstance(t, float) or isinstance(t, int)) and t - t == 0.0):
            self.anomalies["time_invalid"] += 1
            return []
        torques = inp.torque_nm
        for i in range(4):
            tq = torques[i]
            if tq is not None:
                if abs(tq) <= TORQUE_MAX_NM:
                    self.torque_nm[i] = tq
                    gap = t - self._torque_t[i]
                    if 0.0 < gap < TORQUE_GAP_S:
                        p = self._torque_dt[i]
                        self._torque_dt[i] = gap if p == 0.0 else p + (gap - p) * 0.0625
                    self._torque_t[i] = t
                else:
                    self.anomalies["torque_invalid"] += 1
        events: list[FaultEvent] = []
        omegas = inp.omega_rad_s
        # Two passes: every speed of the frame is accepted (and becomes the wheel's
        # latest) before any wheel is stepped, so the reference speed and the
        # common-mode test of each wheel see the whole frame, not the wheels before it.
        accepted = 0  # bit i: wheel i's speed accepted; bit 4 + i: it resyncs
        for i in range(4):
            om = omegas[i]
            if om is None:
                continue
            if not abs(om) <= OMEGA_MAX_RAD_S:
                self.anomalies["speed_invalid"] += 1
                continue
            status = self._accept(i, t)
            if status >= 0:
                self._omega_raw[i] = om
                self.omega_last[i] = om * self.radius_scale[i]
                accepted |= (1 << i) | (status << (4 + i))
        if accepted == 0:
            return events
        self._update_torque_acting(t)  # (once per frame: the torques are the frame's now)
        self._update_event_sign()
        self._update_curve(t)
        for i in range(4):
            if accepted & (1 << i):
                om = self.omega_last[i]
                assert om is not None
                ev = self._speed_sample(i, t, om, bool(accepted & (1 << (4 + i))))
                if ev is not None:
                    events.append(ev)
        self._learn_radius(t)
        return events

    def _newton_ref(self, ref: float, t: float, sign: float) -> float:
        """The reference speed ``ref`` [rad/s] of a vehicle event at ``t`` (``sign`` 1:
        the car brakes, -1: it drives), held to the speeds the car can have: the one
        before it, moved at a rate the four wheels' measured friction allows. By the
        paper's eq. 4 summed over the wheels, ``m vdot = sum F``, so ``vdot = g
        mean(mu_meas)`` with each wheel's friction measured through its wheel equation,
        whatever its load; that is on the torque map, which the torque check accepts
        when the wheels' mean friction is k times the car's acceleration, k in
        TORQUE_SLOPE_OK: so vdot lies within ``g mean(mu_meas) / k`` for those k, give
        or take NEWTON_SLACK_G. Until the check has judged the map in the event's
        direction (TORQUE_FIT_MIN_WINDOWS windows, a slope in TORQUE_SLOPE_OK) the
        torques are no evidence and ``ref`` stands.

        ``ref`` (the fastest wheel while the car brakes, the slowest while it drives) is
        the car's speed while one wheel rolls; when every wheel slips at once (a snow
        stop whose ABS cycles two wheels in phase) it falls with them, up to the car's
        whole speed below it, and a wheel released from an ABS cycle spins up past the
        car's speed for a few samples (its bristles unwinding); neither is a speed the
        car can reach in the time. Unchanged at the event's first sample (the median
        before it, of slipping and rolling wheels, is no speed of the car's to start
        from), without all four wheels' friction, across a gap of TORQUE_GAP_S, or when
        the time base went backwards."""
        dt = t - self._vn_t
        if not self._vn_event or not 0.0 <= dt < TORQUE_GAP_S:
            return ref
        k = 1 if sign > 0.0 else 0
        sxx = self.torque_fit_sxx[k]
        if self.torque_fit_n[k] < TORQUE_FIT_MIN_WINDOWS or not sxx > 0.0:
            return ref
        lo, hi = TORQUE_SLOPE_OK
        if not lo <= self.torque_fit_sxy[k] / sxx <= hi:
            return ref  # a map the torque check rejects (it says so)
        total = 0.0
        for w in range(4):
            obs = self.observers[w]
            if obs is None or self.sensor_bad[w]:
                return ref
            total += obs.mu_meas
        acc = GRAVITY_M_S2 * 0.25 * total / self.model.r_m  # [rad/s^2], on the map
        slack = NEWTON_SLACK_G * GRAVITY_M_S2 / self.model.r_m
        a_lo = acc / lo
        a_hi = acc / hi
        if a_lo > a_hi:
            a_lo, a_hi = a_hi, a_lo
        base = self._vn_ref
        top = base + (a_hi + slack) * dt
        if ref > top:
            return top
        bottom = base + (a_lo - slack) * dt
        if ref < bottom:
            return bottom
        return ref

    def _learn_radius(self, t: float) -> None:
        """One step of the rolling-radius mean (module doc, "Rolling radius") once every
        wheel has a sample newer than the last step's: only while the car cruises
        (every wheel live, rolling and at most lightly braked or driven, at
        ``RADIUS_LEARN_MIN_SPEED_M_S`` or more); the time it learns from is the time
        since the last step, at most 0.1 s."""
        t0 = self._radius_t
        if t < t0:
            self._radius_t = t0 = -math.inf  # the time base went backwards: start anew
        tl = self.t_last
        for k in range(4):
            tk = tl[k]
            if tk is None or not tk > t0:
                return
        self._radius_t = t
        dt = t - t0
        if dt > 0.1:
            dt = 0.1
        raw = self._omega_raw
        bad = self.sensor_bad
        rules = self.rules
        last = self._last_slip_s
        hold = self._common_hold_s
        lim = self._radius_torque_nm
        for k in range(4):
            lk = last[k]
            if bad[k] or rules[k].stale or (lk <= t and t - lk <= hold):
                return
            if abs(self._tq_act[k]) > lim:
                return
        v = 0.25 * self.model.r_m * (raw[0] + raw[1] + raw[2] + raw[3])
        if not v >= RADIUS_LEARN_MIN_SPEED_M_S:
            return
        c = self._radius_c
        if radius_update(c, raw, dt / RADIUS_LEARN_TAU_S):
            self.radius_learned_s += dt
            self._radius_unc = radius_uncertainty(self.radius_learned_s)
            self._scale_radii()

    def _accept(self, i: int, t: float) -> int:
        """Whether wheel ``i``'s speed sample at ``t`` is used: -1 no (counted), 0 yes,
        1 yes, after a resynchronising gap (see the module doc)."""
        if self.observers[i] is None:
            return 0
        t_prev = self.t_last[i]
        assert t_prev is not None
        dt = t - t_prev
        if abs(dt) > self.resync_gap_s:
            self.anomalies["time_resync"] += 1
            return 1
        if dt == 0.0:
            self.anomalies["time_repeat"] += 1
            return -1
        if dt < 0.0:
            self.anomalies["time_backwards"] += 1
            return -1
        return 0

    def _in_event(self, t: float) -> bool:
        """Whether a vehicle event holds at ``t``: ``common_mode_wheels`` or more wheels
        slipped within ``common_mode_hold_s`` (as of the samples before)."""
        last = self._last_slip_s
        hold = self._common_hold_s
        n_recent = 0
        for k in range(4):
            lk = last[k]
            if lk <= t and t - lk <= hold:  # (lk > t: the time base went backwards)
                n_recent += 1
        return n_recent >= self._common_mode_wheels

    def _update_torque_acting(self, t: float) -> None:
        """Each wheel's torque at the frame time ``t`` as evidence of what pushes the
        wheel [N m] (``_tq_act``): its latest sample, or 0 once that is older than
        ``TORQUE_STALE_PERIODS`` of its periods (``TORQUE_GAP_S`` while the period is
        not known): a brake torque held over a gap in the torque frames (a bus off, the
        end of one drive and the start of the next) is no brake that locks a wheel now."""
        act = self._tq_act
        for i in range(4):
            p = self._torque_dt[i]
            limit = TORQUE_STALE_PERIODS * p if p > 0.0 else TORQUE_GAP_S
            act[i] = self.torque_nm[i] if t - self._torque_t[i] <= limit else 0.0

    def _update_event_sign(self) -> None:
        """``_torque_sign``: 1 if the car brakes, -1 if it drives: the sign of the wheels'
        torque sum when it last was at least the torque that locks or spins a wheel
        (``SENSOR_SLIP_MU_MIN`` of friction's worth; 0 before any). A sum below that is
        no direction: torque noise around an ABS or TCS release, on a launch of wheels
        spun up after the TCS cut the drive, flipped the event reference between the
        fastest and the slowest wheel from one sample to the next."""
        tq = self._tq_act
        tsum = tq[0] + tq[1] + tq[2] + tq[3]
        lim = self._slip_torque_nm
        if tsum != 0.0 and tsum >= lim:
            self._torque_sign = 1.0
        elif tsum != 0.0 and tsum <= -lim:
            self._torque_sign = -1.0

    @property
    def curvature_per_m(self) -> float:
        """The curvature of the car's path the wheel speeds show [1/m] (> 0: left)."""
        return 2.0 * self.side_ratio / self._track_m

    def _update_curve(self, t: float) -> None:
        """The side ratio ``u`` and the speed factors from the latest wheel speeds
        (module doc, "Curves"): the two axles' readings when they agree and explain all
        four wheels (a curve moves both), else the reading of the one axle whose wheels
        both roll while the other's do not; bounded by physics, and no faster than a
        driver can steer since the last; held otherwise."""
        om = self.omega_last
        bad = self.sensor_bad
        rules = self.rules
        last = self._last_slip_s
        hold = self._common_hold_s
        live = [False, False, False, False]
        roll = [False, False, False, False]
        total = 0.0
        n = 0
        for k in range(4):
            w = om[k]
            if w is not None and not bad[k] and not rules[k].stale:
                total += w
                n += 1
                live[k] = True
                roll[k] = not (last[k] <= t and t - last[k] <= hold)
        if n == 0:
            return
        v = self.model.r_m * total / n
        if v < 0.5 * self._min_speed_m_s:
            return  # too slow to read a curve (it is held until the car moves again)
        u_max = side_ratio_max(v, self._track_m)
        u_f = u_r = math.nan
        w0, w1, w2, w3 = om[0], om[1], om[2], om[3]
        if live[0] and live[1] and w0 is not None and w1 is not None:
            u_f = side_ratio_front(w0, w1, self._lam)
        if live[2] and live[3] and w2 is not None and w3 is not None:
            u_r = side_ratio_rear(w2, w3)
        f_ok = abs(u_f) <= u_max  # (False for nan)
        r_ok = abs(u_r) <= u_max
        f_roll = roll[0] and roll[1]
        r_roll = roll[2] and roll[3]
        agree = False
        um = 0.0
        kf0 = (1.0, 1.0, 1.0, 1.0)
        tol = CURVE_AGREE_SLIP * self._slip_thr_m_s
        if f_ok and r_ok and abs(u_f - u_r) * v <= tol:
            # one curve for both axles; it is the car's if it explains all four wheels
            # (in an ABS stop the two axles' readings can agree while one axle slips)
            um = 0.5 * (u_f + u_r)
            kf0 = speed_factors(um, self._lam)
            assert w0 is not None and w1 is not None and w2 is not None and w3 is not None
            n0, n1, n2, n3 = w0 / kf0[0], w1 / kf0[1], w2 / kf0[2], w3 / kf0[3]
            agree = self.model.r_m * (max(n0, n1, n2, n3) - min(n0, n1, n2, n3)) <= tol
        if agree:
            u = um  # a curve that explains every wheel (whatever the slip flags say)
        elif f_ok and f_roll and not r_roll:
            u = u_f  # the rear axle slips (or is blind): the front's reading
        elif r_ok and r_roll and not f_roll:
            u = u_r
        else:
            return  # they disagree: a slip starting on one of them; or no reading
        cur = self.side_ratio
        dt = t - self._curve_t
        if dt >= 0.0 and abs(u - cur) > self._u_rate * dt:
            return  # faster than any steering: a slip starting on the axle read
        # (dt < 0: the time base went backwards; the first reading: dt is inf)
        self._curve_t = t
        lateral = abs(u) * 2.0 / self._track_m * v * v
        if lateral > self.lateral_max_m_s2:
            self.lateral_max_m_s2 = lateral
        if u != cur:
            self.side_ratio = u
            kf = kf0 if agree else speed_factors(u, self._lam)  # (agree: computed above)
            self._kin = [kf[0], kf[1], kf[2], kf[3]]

    def _sensor_test(self, i: int, t: float, omega: float, in_event: bool) -> bool:
        """The plausibility of wheel ``i``'s speed sample ``omega`` at ``t`` (module doc,
        "Wheel-speed sensors"; ``in_event``: a vehicle event holds): updates its
        SENSOR_FAULT flag; True if the wheel is held (this sample implausible, or the
        wheel in SENSOR_FAULT)."""
        rules = self.rules
        omega_last = self.omega_last
        bad = self.sensor_bad
        n = 0
        total = 0.0
        lo = math.inf
        hi = -math.inf
        for k in range(4):
            w = omega_last[k]
            if k != i and w is not None and not bad[k] and not rules[k].stale:
                n += 1
                total += w
                lo = w if w < lo else lo
                hi = w if w > hi else hi
        if n < 2:
            return self._implausible[i] or bad[i]  # nothing to compare with
        ref = med = total - lo - hi if n == 3 else 0.5 * total
        sign = self._torque_sign
        if in_event and sign != 0.0:
            # in a vehicle event the median is no reference (two driven wheels spinning
            # put it at their speed): the wheel nearest the car's speed is, as for the
            # reference speed (module doc)
            ref = hi if sign > 0.0 else lo
        r = self.model.r_m
        moved = 0.0  # the change since the wheel's last other value (0: none)
        prev = self._held_omega[i]
        raw = self._omega_raw[i]  # (frozen: the sample as it came, not over its radius)
        if raw != prev:  # (nan: none yet)
            if prev == prev:
                moved = raw - prev
            self._held_omega[i] = raw
            self._held_ref[i] = ref
            self._held_med[i] = med
            self._held_t[i] = t
            frozen = False
        else:
            # unchanged for common_mode_hold_s while both the others' median and the
            # reference moved by the slip threshold (the event reference jumps between
            # wheels from one sample to the next, the median follows two spinning ones,
            # and a rolling wheel's reading may well repeat over a few samples)
            t_set = self._held_t[i]
            thr = self._slip_thr_m_s
            frozen = (t_set <= t and t - t_set >= self._common_hold_s
                      and r * abs(med - self._held_med[i]) >= thr
                      and r * abs(ref - self._held_ref[i]) >= thr)
        tq_i = self._tq_act[i]
        if tq_i >= self._slip_torque_nm:
            self._braked_t[i] = t
        elif tq_i <= -self._slip_torque_nm:
            self._driven_t[i] = t
        if r * abs(ref) < self._min_speed_m_s:
            return self._implausible[i] or bad[i]  # too slow to tell
        now = frozen or abs(omega - ref) > SENSOR_RATIO_MAX * abs(ref)
        # (in a vehicle event either way: when several wheels lock or spin, the others'
        # speeds are no measure of which way this one slips)
        t_tq = (max(self._braked_t[i], self._driven_t[i]) if in_event
                else self._braked_t[i] if omega < ref else self._driven_t[i])
        if now and ((t_tq <= t and t - t_tq <= self._common_hold_s)
                    or moved * (ref - omega) > 0.0):
            # a lock under the brake or a spin under the drive, or the wheel on its way
            # back after one (an ABS or TCS release, a low-grip wheel spinning down): a
            # slip, which the rules judge; it says nothing of the sensor (a dead one
            # reads 0 while braked too, and neither it nor a frozen one moves back)
            self._implausible[i] = False
            return bad[i]
        self._implausible[i] = now
        if now:
            self.sensor_held_samples[i] += 1
        if now != bad[i]:
            t0 = self._sensor_run_t[i]
            if not t0 <= t:  # (nan: no run; t < t0: the time base went backwards)
                self._sensor_run_t[i] = t0 = t
            if t - t0 >= self._sensor_s - 1e-6:
                self._sensor_run_t[i] = math.nan
                bad[i] = now
                rules[i].sensor_fault = now
                if now:
                    self._n_sensor_bad += 1
                    self.sensor_faults[i] += 1
                    rules[i].end_excitation()
                    self._drop_pending(i)
                    self._alone_since[i] = None
                    self._slip_since[i] = None
                else:
                    self._n_sensor_bad -= 1
        else:
            self._sensor_run_t[i] = math.nan
        return now or bad[i]

    def _speed_sample(self, i: int, t: float, omega: float, resync: bool) -> FaultEvent | None:
        obs = self.observers[i]
        judge = True
        t_prev = self.t_last[i]
        dt = 0.0 if t_prev is None else t - t_prev
        in_event = self._in_event(t)
        held = self._sensor_test(i, t, omega, in_event) if self._sensor_s > 0.0 else False
        was_bad = self.sensor_bad[i]
        if was_bad and dt > 0.0 and t_prev is not None:
            self.sensor_fault_time_s[i] += min(dt, 0.1)

        # The reference speed: the median of the latest speeds of the live wheels, each
        # over its speed factor in the curve the car is in (``omega_k / k_k``: the speed
        # of the rear axle centre that wheel shows; module doc, "Curves"); this wheel's
        # reference is k_i times it. (At most four values: the median is
        # (sum - min - max) / (n - 2) for n = 3, 4, the mean for n = 1, 2; no sort.)
        rules = self.rules
        omega_last = self.omega_last
        kin = self._kin
        live = 0  # bit k: wheel k is live
        n_live = 0
        total = 0.0
        lo = math.inf
        hi = -math.inf
        sensor_bad = self.sensor_bad
        for k in range(4):
            w = omega_last[k]
            if w is not None and not sensor_bad[k] and (k == i or not rules[k].stale):
                live |= 1 << k
                n_live += 1
                w = w / kin[k]
                total += w
                lo = w if w < lo else lo
                hi = w if w > hi else hi
        if n_live == 0:  # (only this wheel, in SENSOR_FAULT: no reference)
            n_live = 1
            total = lo = hi = omega / kin[i]
        ref = (total - lo - hi) / (n_live - 2) if n_live >= 3 else total / n_live
        sign = self._torque_sign  # 1: the car brakes, -1: it drives; 0: no torque yet
        if n_live >= 3 and sign != 0.0:
            # In a vehicle event the median is no reference: with two wheels in an ABS
            # cycle it is the mean of a slipping and a rolling one. A braked wheel turns
            # no faster than the vehicle (r omega <= v) and a driven one no slower, so
            # the fastest wheel while the car brakes, the slowest while it drives, is
            # the one nearest the vehicle's speed (ABS and TCS cycle the wheels out of
            # phase: one is always near it). The event is the one of the samples before
            # (the common-mode count below needs this reference to update the slips).
            # Between torques (an ABS or TCS release, the driver off both pedals) the car
            # brakes or drives as it last did: wheels still slow from a brake or fast
            # from a spin are on their way back to its speed.
            if in_event:
                ref = self._newton_ref(hi if sign > 0.0 else lo, t, sign)
        if t >= self._vn_t or t < self._vn_t - TORQUE_GAP_S:
            self._vn_ref = ref
            self._vn_t = t
            self._vn_event = in_event and n_live >= 3 and sign != 0.0
        r = self.model.r_m
        ot = self._odo_t
        if t > ot:
            if ot > -math.inf and t - ot < TORQUE_GAP_S:
                self._odo_m += r * ref * (t - ot)
            self._odo_t = t
            self._v_m_s = r * ref
        elif t < ot:
            self._odo_t = t  # the time base went backwards: no distance across it
        # the excitation threshold, and what the rolling radii not learnt yet may explain
        thr = self._slip_thr_m_s + self._radius_unc * r * ref
        moving = r * ref >= self._min_speed_m_s  # near standstill nothing is judged
        rolling = False
        ref_i = kin[i] * ref  # this wheel's reference speed [rad/s]
        if n_live >= 3:
            meas = r * (ref_i - omega)
            excited = moving and abs(meas) >= thr
            rolling = moving and not excited  # a rolling wheel bounds theta (observer)
            # A vehicle event (ABS/TCS, pulling away): common_mode_wheels or more wheels
            # slipped within the last common_mode_hold_s, at once or in turn (slip
            # control cycles the wheels out of phase, so one slips alone in between).
            lim = thr / r
            last = self._last_slip_s
            hold = self._common_hold_s
            n_recent = 0
            for k in range(4):
                if live & (1 << k):
                    w = omega_last[k]
                    if w is not None and abs(kin[k] * ref - w) >= lim:
                        last[k] = t
                lk = last[k]
                if lk > t:
                    last[k] = lk = -math.inf  # the time base went backwards
                if t - lk <= hold:
                    n_recent += 1
            common = n_recent >= self._common_mode_wheels
            quiet = n_recent == 0  # no wheel slipped within common_mode_hold_s
            # nor this wheel's axle: slip control then modulates neither its torque nor
            # its mate's (a rear wheel rolls while ABS cycles the front ones)
            axle_quiet = t - last[i] > hold and t - last[i ^ 1] > hold
            vref: float | None = r * ref_i
        else:
            meas = 0.0
            excited = moving and obs is not None and abs(obs.x3_m_s) >= thr
            common = False
            quiet = axle_quiet = False
            vref = None
        if held or (n_live < 3 and self._n_sensor_bad > 0):
            # a broken speed, or no reference left without the broken ones: nothing is
            # learnt or judged (module doc, "Wheel-speed sensors")
            excited = rolling = quiet = axle_quiet = False
        elif self.sensor_bad[i ^ 1]:
            # the axle mate is blind: a slip of the driven axle (pulling away) would show
            # as this wheel slipping alone, and rule 1's differential residual has no
            # mate; the wheel adapts, as in a vehicle event, but is not judged
            common = True
        self.common_mode = common
        if common:
            rules[i].end_excitation()  # rule 2's hold ends where a vehicle event begins
        # the observer integrates finely while this wheel slips (slip_substep_s), from
        # a fifth of the excitation threshold on: the transient starts before
        slipping = abs(meas) >= 0.2 * thr or (obs is not None and abs(obs.x3_m_s) >= 0.2 * thr)
        adapt = excited  # every slipping wheel learns, common-mode slip included
        excited = excited and not common  # but only a wheel slipping alone is judged
        # A lone-slip episode opens at the first sample a wheel slips alone and is
        # confirmed lone_slip_min_s later unless a common-mode slip came first (a second
        # wheel joined: pulling away, the first wheel of an ABS stop), which vetoes it.
        # Rule 1 holds the samples of an unconfirmed episode and judges them, in order,
        # on confirmation: the wait delays an alarm by lone_slip_min_s, loses no sample.
        # (Held samples exist only inside an unconfirmed episode: appended while it
        # waits, judged at its confirmation, dropped when it is vetoed or restarted.)
        # every slip gives a grip reading (below), in a vehicle event too
        since = self._slip_since[i]
        if since is not None and (t < since or resync):
            since = None  # the time base went backwards; or a gap: that slip is unknown
        if since is None:
            if adapt:
                since = t
                self._slip_read[i] = False
                self._slip_along[i] = False
        elif self._slip_read[i] and not adapt:
            since = None  # read, and over
        self._slip_since[i] = since
        if adapt and not self._slip_read[i]:
            # vr = v - r omega and the torque (> 0 brakes) have the same sign
            s_m_s = meas if n_live >= 3 else (obs.x3_m_s if obs is not None else 0.0)
            if s_m_s * self._tq_act[i] > 0.0:
                self._slip_along[i] = True
        start = self._alone_since[i]
        if start is not None and (t < start or resync):  # (as above): start anew
            self._drop_pending(i)
            self._alone_since[i] = start = None
        if common:
            if start is not None:
                if not self._episode_confirmed[i]:
                    self.lone_slips["vetoed"] += 1
                    self._drop_pending(i)
                self._alone_since[i] = start = None
        elif excited and start is None:
            self._alone_since[i] = start = t
            self._episode_confirmed[i] = False
            self._slide_hit[i] = False
            self._episode_judged[i] = True
            self.slip_theta_hat[i] = obs.theta_hat if obs is not None else self.theta0
        confirmed = False
        if start is not None:
            confirmed = (t - start >= self._lone_min_s - 1e-6  # to a microsecond
                         or len(self._pending_t[i]) >= PENDING_MAX_SAMPLES)
            if confirmed:
                if not self._episode_confirmed[i]:
                    self._episode_confirmed[i] = True
                    self.lone_slips["confirmed"] += 1
                    self._breakaway_test(i, t)
                if not excited:
                    self._alone_since[i] = None  # the confirmed episode is over
        if (since is not None and not self._slip_read[i] and not held
                and t - since >= self._lone_min_s - 1e-6):
            self._read_grip(i, t)
        if adapt and obs is not None and not resync:
            self.learned_s[i] += min(dt, 0.1)
        if dt > 0.0 and not resync:
            if adapt:
                self.excited_s[i] += min(dt, 0.1)
            if excited or rules[i].observable(t):
                self.judged_s[i] += min(dt, 0.1)
        self.slip_measured_m_s[i] = meas

        if obs is None:
            theta = self._theta_restored[i]
            obs = WheelObserver(self.model, self.theta0 if theta is None else theta, omega)
            self.observers[i] = obs
            judge = False
            residual = 0.0
        elif resync or was_bad:
            obs.resync(omega)  # (in SENSOR_FAULT the observer is held at its measurement)
            judge = False
            residual = 0.0
        else:
            # the torque is this interval's, unless torque frames were lost: it is older
            # than TORQUE_STALE_PERIODS of its periods
            p = self._torque_dt[i]
            fresh = p == 0.0 or t - self._torque_t[i] <= TORQUE_STALE_PERIODS * p
            if not fresh:
                self.torque_stale_samples[i] += 1
            residual = obs.step(dt, omega, self.torque_nm[i], adapt, vref, slipping, rolling,
                                fresh)
        # the largest |x1_meas| of the last breakaway_window_s: the maximum of this
        # bucket and the one before (so between a half and a whole window back)
        x1a = abs(obs.x1_meas)
        t_b = self._x1_bucket_t[i]
        if not t_b <= t < t_b + self._bucket_s:
            keep = t_b <= t < t_b + 2.0 * self._bucket_s  # the bucket before is recent
            self._x1_peak_prev[i] = self._x1_peak[i] if keep else 0.0
            self._x1_peak[i] = 0.0
            self._x1_bucket_t[i] = t
        if x1a > self._x1_peak[i]:
            self._x1_peak[i] = x1a
        if n_live >= 3 and not held:
            if moving:
                self._slide_test(i, t, meas, obs.x1_meas, rolling and axle_quiet, excited)
            self._torque_check(i, t, obs.x1_meas, r * ref, rolling and quiet and not resync)
        self.t_last[i] = t
        self.samples[i] += 1
        judged = residual
        if self._differential:
            mate = self.observers[i ^ 1]  # FL<->FR, RL<->RR
            if mate is not None:
                judged = residual - mate.residual_rad_s
        armed = self.learned_s[i] >= self._arm_learning_s
        judge = judge and armed and excited and self._episode_judged[i]
        if confirmed and self._pending_t[i]:
            self._flush_pending(i)  # the episode was confirmed at this sample
        if judge and not confirmed:
            self._pending_t[i].append(t)
            self._pending_r[i].append(judged)
            judge = False
        sink = self.judged_sink
        if judge and sink is not None:
            sink.append((i, t, judged))
        upd = rules[i].update(t, judged, obs.theta_hat, excited, judge_residual=judge)
        for rule in upd.raised:
            self.alarms[(i, rule)] += 1
            if rule == Rule.JUMP:
                self._note_raise(i, rule, "residual", judged,
                                 float(self.rule_params.residual_threshold_rad_s))
            else:
                self._note_raise(i, rule, "band", obs.theta_hat - self.band.theta_bar,
                                 float(self.band.dtheta_max))
        if upd.state == self._state[i]:
            return None
        return self._transition(i, t, upd.state)

    def _slide_test(self, i: int, t: float, s_m_s: float, x1: float, rolling: bool,
                    alone: bool) -> None:
        """The rolling bound and the slide test of wheel ``i`` at ``t`` (module doc).

        ``s_m_s`` is the measured slip ``r (omega_ref - omega)``, ``x1`` the measured
        bristle friction, ``rolling`` whether the wheel rolls with neither wheel of
        its axle slipping within ``common_mode_hold_s`` (slip control modulates the
        torque at 10-40 kN m/s, which puts a frame's timing error into ``x1_meas``:
        bounds carried then read up to 8 % tight), ``alone`` whether it slips outside
        a vehicle event. A rolling sample tightens the bound
        ``theta <= mu_s / |x1|``; a sliding one, with the friction opposing the slip,
        reads ``theta_s = g(|s|) / |x1|``; ``jump_trigger_samples`` readings in a row
        above ``(1 + slide_error)`` times the bound aged by ``tau`` mark the lone
        slip, and a marked lone slip raises JUMP_FAULT once it is confirmed."""
        self._slide_read(i, t, s_m_s, x1, rolling, alone)
        if self._slide_hit[i] and self._episode_confirmed[i]:
            self._slide_hit[i] = False
            if self.rules[i].raise_jump():
                self.alarms[(i, Rule.JUMP)] += 1
                self.slide_alarms[i] += 1
                self._note_raise(i, Rule.JUMP, "slide", self._slide_hit_ratio[i],
                                 self._slide_limit)

    def _torque_check(self, i: int, t: float, x1: float, v_m_s: float, quiet: bool) -> None:
        """The torque check (counters only): a rolling wheel carries the friction its
        torque implies through the wheel equation, ``x1_meas``; more than TORQUE_MU_MAX
        is a wrong scale. Over windows of TORQUE_WINDOW_S in which every sample rolled
        quietly, the wheels' mean ``x1_meas`` is the vehicle's deceleration in g (``m
        vdot = 4 F``, the paper's eq. 4, less rolling resistance and drag): the fit of
        one to the other has slope 1 when the torques are right, -1 with the wrong sign,
        and k when they are k times too large (less than 1 when a torque, e.g. the brakes,
        is not mapped)."""
        if not quiet:
            self._tw_t0 = math.nan  # the window is broken
            return
        self.torque_rolling[i] += 1
        a = abs(x1)
        if a > TORQUE_MU_MAX:
            self.torque_implausible[i] += 1
        if a > self.torque_mu_max[i]:
            self.torque_mu_max[i] = a
        t0 = self._tw_t0
        if not t0 <= t:  # (NaN: no window open; t < t0: the time base went backwards)
            self._tw_t0 = t
            self._tw_v0 = v_m_s
            self._tw_sum = 0.0
            self._tw_n = 0
            return
        self._tw_sum += x1
        self._tw_n += 1
        if t - t0 < TORQUE_WINDOW_S:
            return
        acc_g = (v_m_s - self._tw_v0) / ((t - t0) * GRAVITY_M_S2)
        if abs(acc_g) >= TORQUE_MIN_ACCEL_G:
            k = 0 if acc_g > 0.0 else 1
            self.torque_fit_n[k] += 1
            self.torque_fit_sxy[k] += acc_g * self._tw_sum / self._tw_n
            self.torque_fit_sxx[k] += acc_g * acc_g
        self._tw_t0 = t
        self._tw_v0 = v_m_s
        self._tw_sum = 0.0
        self._tw_n = 0

    def torque_fit(self) -> dict[str, dict[str, float | int | None]]:
        """The torque check's fit, driving and braking: windows, and the slope of the
        wheels' mean measured friction against the vehicle's acceleration in g (None
        without windows)."""
        out: dict[str, dict[str, float | int | None]] = {}
        for k, name in enumerate(("drive", "brake")):
            n = self.torque_fit_n[k]
            sxx = self.torque_fit_sxx[k]
            out[name] = {"windows": n,
                         "slope": self.torque_fit_sxy[k] / sxx if n and sxx > 0.0 else None}
        return out

    def _roll_bound(self, i: int, t: float) -> float:
        """Wheel ``i``'s rolling bound on theta aged to ``t``: ``theta_roll + tau (t -
        t_roll)``; inf without one."""
        rt = self.roll_bound_t_s[i]
        if rt == -math.inf or rt > t:
            return math.inf
        return self.roll_bound_theta[i] + self._tau_per_s * (t - rt)

    def _slide_read(self, i: int, t: float, s_m_s: float, x1: float, rolling: bool,
                    alone: bool) -> None:
        """The reading half of :meth:`_slide_test`: the bound, the window, the mark."""
        m = self.model
        x1a = abs(x1)
        win = self._slide_win[i]
        rt = self.roll_bound_t_s[i]
        if rt > t:  # the time base went backwards: the bound is from another time
            self.roll_bound_theta[i] = math.inf
            self.roll_bound_t_s[i] = rt = -math.inf
        if rolling:
            win.clear()
            if x1a > 0.0:
                b = m.mu_s / x1a
                if rt == -math.inf or b < self._roll_bound(i, t):
                    self.roll_bound_theta[i] = b
                    self.roll_bound_t_s[i] = t
            return
        if not (alone and s_m_s * x1 < 0.0):  # (sliding: the friction opposes the slip)
            win.clear()
            return
        g = m.mu_c + m.dmu * math.exp(-math.sqrt(abs(s_m_s) * m.inv_vs))
        theta_s = g / x1a
        self.slide_theta[i] = theta_s
        if rt == -math.inf or theta_s > self._reading_max:
            win.clear()
            return
        ratio = theta_s / self._roll_bound(i, t)
        n = self._slide_n
        full = len(win) >= n - 1
        low = ratio
        for v in win:
            if v < low:
                low = v
        win.append(ratio)
        if len(win) > n - 1:
            del win[0]
        if not full:
            return
        if low > self.slide_ratio_max[i]:
            self.slide_ratio_max[i] = low
        if low > self._slide_limit and self._alone_since[i] is not None:
            if not self._slide_hit[i] or low > self._slide_hit_ratio[i]:
                self._slide_hit_ratio[i] = low
            self._slide_hit[i] = True

    def _grip_reading(self, i: int) -> float:
        """``mu_s / max |x1_meas|`` of wheel ``i`` over the last breakaway window."""
        pk = self._x1_peak[i]
        if self._x1_peak_prev[i] > pk:
            pk = self._x1_peak_prev[i]
        return self.model.mu_s / pk if pk > 0.0 else math.inf

    def _ref_change(self, i: int, theta: float, t: float, sign: float) -> float:
        """How far ``theta``, read at ``t``, lies beyond wheel ``i``'s reference less
        the drift allowance: ``sign (theta - theta_ref) - breakaway_drift_per_s (t -
        t_ref)``; sign 1 is less grip, -1 more. -inf without a reference (one from
        after ``t``, the time base having gone backwards, is dropped)."""
        ref = self._grip_ref[i]
        t_ref = self._grip_ref_t[i]
        if t_ref > t:
            self._grip_ref[i] = ref = math.inf
            self._grip_ref_t[i] = -math.inf
            self._ref_hist_t[i].clear()
            self._ref_hist_th[i].clear()
        if ref == math.inf:
            return -math.inf
        drift = self._drift_per_s
        if sign < 0.0:
            return ref - drift * (t - t_ref) - theta
        # less grip: beyond each reference of the last common_mode_hold_s, aged
        hi = ref + drift * (t - t_ref)
        ht = self._ref_hist_t[i]
        hth = self._ref_hist_th[i]
        hold = self._ref_hold_s
        for k in range(len(ht)):
            tk = ht[k]
            if tk <= t and t - tk <= hold:
                v = hth[k] + drift * (t - tk)
                if v > hi:
                    hi = v
        return theta - hi

    def _grip_step(self, i: int, theta: float, t: float) -> bool:
        """Whether ``theta``, read at ``t``, shows less grip than wheel ``i``'s reference
        by more than drift allows: ``theta - theta_ref >= breakaway_dtheta_min +
        breakaway_drift_per_s (t - t_ref)``. False without a reference."""
        return self._ref_change(i, theta, t, 1.0) >= self._breakaway_dtheta

    def _step_size(self, base: float) -> float:
        """The smallest step of less grip above a reading ``base`` (the reference, or
        the mate's reading): ``breakaway_dtheta_min``, or the two readings' relative
        error, ``2 e / (1 - e) base`` with ``e = slide_error``, whichever is more."""
        rel = self._step_rel * base
        d = self._breakaway_dtheta
        return rel if rel > d else d

    def _grip_gain(self, i: int, theta: float, t: float, size: float) -> bool:
        """Whether ``theta``, read at ``t``, shows more grip than wheel ``i``'s reference
        by ``size`` plus the drift allowance (``_grip_step`` the other way); False
        without a reference or with ``breakaway_gain_readings`` 0."""
        return self._gain_n > 0 and self._ref_change(i, theta, t, -1.0) >= size

    def _at_once(self, excess: float, base: float) -> bool:
        """Whether a reading ``excess`` above ``base`` (the reference, or the mate's
        reading) is a step to raise at once: ``breakaway_step_at_once_dtheta`` or
        ``breakaway_step_at_once_ratio * base``, whichever is less (0 turns either
        off). A reading's error is relative (``mu_s / max |x1_meas|``), so a step of
        half of a low theta says more than one of a third of a high theta."""
        big = self._step_at_once
        ratio = self._step_at_once_ratio
        return (big > 0.0 and excess >= big) or (ratio > 0.0 and excess >= ratio * base)

    def _read_grip(self, i: int, t: float, lone: bool = False) -> bool:
        """Read wheel ``i``'s current slip at ``t``; returns whether the reading shows
        less grip than the wheel is known to have: a step against its reference, or
        no reference to judge it against (the breakaway test's second count).

        A reading above ``breakaway_theta_max`` is no grip reading (the wheel slipped
        carrying next to no friction, as in an ABS release, or no torque is measured)
        and changes nothing else. (That is not the projection bound ``theta_max``: a
        tire that loses grip on snow reads 5.5-6.5, and readings run up to 10 % high.)
        A grip reading is judged against the axle mate's (:meth:`_judge_reading`):
        when the mate is slipping too and has not been read yet, this one waits for
        it (at most ``lone_slip_min_s``), so that two wheels of an axle that break
        away together are judged on both readings, whichever sample came first.
        ``lone``: the reading is of a confirmed lone slip (no other wheel slipped
        within ``common_mode_hold_s``); one that still waits for a mate that began
        to slip in the same frame is judged as not lone.
        """
        theta = self._grip_reading(i)
        self.breakaway_theta[i] = theta
        self.breakaway_t_s[i] = t
        self._slip_read[i] = True
        self._read_along[i] = self._slip_along[i]
        step = self._grip_step(i, theta, t)
        loss = step or self._grip_ref[i] == math.inf
        m = i ^ 1
        if theta <= self._reading_max:
            if self._slip_since[m] is not None and not self._slip_read[m]:
                self._read_waits[i] = True  # judged when the mate's slip is read
            else:
                self._judge_reading(i, theta, t, lone)
        if self._read_waits[m]:
            self._read_waits[m] = False
            self._judge_reading(m, self.breakaway_theta[m], self.breakaway_t_s[m])
        return loss

    def _judge_reading(self, i: int, theta: float, t: float, lone: bool = False) -> None:
        """The breakaway step, gain and band on wheel ``i``'s grip reading ``theta``,
        read at ``t`` (its reference is the one it was read against: only this
        method moves it).

        * A step of less grip, against a mate whose latest reading (within
          ``common_mode_hold_s``) was no step against its own reference and reads
          ``breakaway_dtheta_min`` more grip (or no such mate reading), counts;
          ``breakaway_step_readings`` in a row raise JUMP_FAULT (``step_alarms``), one
          at once if it is large (:meth:`_at_once`) against the reference (beyond
          drift) and the mate's reading, or if it was read in a confirmed lone slip
          (``lone``, with ``breakaway_step_at_once_lone``), in either case only if
          the slip read went the way the wheel's torque pushes it (a slip against
          the torque is the reference speed's error, no breakaway). A step does not
          become the reference; one that does not count neither counts nor breaks
          the row. Both differences (to the reference beyond drift, to the mate's
          reading) must also exceed the readings' relative error
          (:meth:`_step_size`); a reading ``breakaway_dtheta_min`` above the
          reference but within that error is left alone: no count, no break, no
          reference.
        * A step of more grip (``_grip_gain``), as large as a step raised at once
          (``breakaway_step_at_once_dtheta``, at least ``breakaway_dtheta_min``),
          counts only against a mate reading within ``common_mode_hold_s``, taken
          after this wheel's reference, that was no gain of its own and reads as much
          less grip (a healthy wheel read 1.1 more grip than its reference twice in a
          snowy stop, one friction peak in two windows; the first readings of a stop
          can read 25 % high on both wheels alike: a mate reading from then shows no
          road the reference did not); ``breakaway_gain_readings`` in a row raise
          JUMP_FAULT too (``step_alarms``). One that counts does not become the
          reference; one that does not is the wheel's grip now, like its mate's.
        * A reading ``breakaway_dtheta_min`` above the band (``theta_bar +
          dtheta_max``) counts against a mate reading within ``common_mode_hold_s``
          inside that limit and ``breakaway_dtheta_min`` below it, or, with no mate
          reading within it, if read in a confirmed lone slip (``lone``) that went
          the way the torque pushes the wheel;
          ``breakaway_band_readings`` in a row raise SHIFT_FAULT (``band_alarms``). One
          that does not count neither counts nor breaks the row; a reading inside the
          limit does.
        * Otherwise the reading becomes the reference.
        """
        if i < 2:
            self._note_front(i, theta)
        d = self._breakaway_dtheta
        if d <= 0.0:
            self._set_ref(i, theta, t)
            return
        m = i ^ 1
        tm = self.breakaway_t_s[m]
        th_m = self.breakaway_theta[m]
        # the mate's latest reading is recent and a grip reading
        near = t - tm <= self._common_hold_s and th_m <= self._reading_max
        over = self._ref_change(i, theta, t, 1.0)  # less grip than the reference, beyond drift
        road = False  # whether the road ahead explained a reading above the band
        if theta >= self._band_out:
            # against a mate reading inside the limit; or, with none, read in a lone
            # slip that went the way the torque pushes the wheel (so it carried its
            # friction, like the slips rule 2 judges)
            if ((near and theta - th_m >= d and th_m < self._band_out)
                    or (not near and lone and self._read_along[i])):
                road = i >= 2 and self._road_ahead(i, theta, self._band_out)
                if road:
                    # the front wheel of this side read it there first: the road (it
                    # neither counts nor breaks the row)
                    self.road_readings[i] += 1
                else:
                    self._band_run[i] += 1
                    if self._band_run[i] == self._band_n and self.rules[i].raise_shift():
                        self.alarms[(i, Rule.SHIFT)] += 1
                        self.band_alarms[i] += 1
                        self._note_raise(i, Rule.SHIFT, "breakaway_band", theta,
                                         self._band_out)
        else:
            self._band_run[i] = 0
        # what the step is measured from: the least grip of the references (aged)
        base = theta - over if over > -math.inf else self._grip_ref[i]
        if over >= d:  # a step
            if over < self._step_size(base):
                return  # within the two readings' error: neither counts nor breaks the row
            # a wheel that loses grip disturbs its mate's readings too, both wheels of
            # an axle stepping at once is the axle's load or the road, and a low
            # reference of the wheel's own is no fault
            if ((not near or theta - th_m >= self._step_size(th_m))
                    and not (near and self._grip_step(m, th_m, tm))):
                self._gain_run[i] = 0
                if i >= 2 and self._road_ahead(i, theta, base + self._step_size(base)):
                    # the front wheel of this side read this grip where this wheel is
                    # now: the road (a patch, a split), not the tire. Like a step it
                    # does not become the reference; it neither counts nor breaks the row
                    if not road:
                        self.road_readings[i] += 1  # (once per reading)
                    return
                self._step_run[i] += 1
                n = self._step_n
                # a step this large (against the reference beyond drift, and the mate's
                # recent reading if any), or one of a wheel slipping alone, raises at
                # once, if the slip read went the way the torque pushes the wheel
                now = n > 0 and self._read_along[i] and (
                    (lone and self._step_at_once_lone)
                    or (self._at_once(over, base)
                        and (not near or self._at_once(theta - th_m, th_m))))
                if (self._step_run[i] == n or now) and self.rules[i].raise_jump():
                    self.alarms[(i, Rule.JUMP)] += 1
                    self.step_alarms[i] += 1
                    # theta read less the reference, against dtheta_min plus the drift
                    # allowed since the reference (over = that difference less the drift)
                    above = theta - self._grip_ref[i]
                    self._note_raise(i, Rule.JUMP, "breakaway_step", above, d + above - over)
            return
        if over >= self._step_rel * base:
            # less grip than the reference beyond the two readings' error and beyond
            # drift, but less than a step: no road does that, and it is not the grip the
            # wheel is known to have either (a drop of grip reads as a staircase, the
            # window's peak friction from before the drop fading out over
            # breakaway_window_s); neither counts, nor breaks the row, nor becomes
            # the reference, until drift explains it
            return
        self._step_run[i] = 0
        g = max(d, self._step_at_once)  # a gain is as large as the smallest target jump
        if (self._grip_gain(i, theta, t, g) and near and tm > self._grip_ref_t[i]
                and th_m - theta >= g and not self._grip_gain(m, th_m, tm, d)):
            self._gain_run[i] += 1
            if self._gain_run[i] == self._gain_n and self.rules[i].raise_jump():
                self.alarms[(i, Rule.JUMP)] += 1
                self.step_alarms[i] += 1
                below = self._grip_ref[i] - theta
                gain = self._ref_change(i, theta, t, -1.0)  # below, less the drift
                self._note_raise(i, Rule.JUMP, "breakaway_gain", below, g + below - gain)
            return
        self._gain_run[i] = 0
        self._set_ref(i, theta, t)

    def _note_front(self, f: int, theta: float) -> None:
        """Keep front wheel ``f``'s reading ``theta`` with where it was read."""
        # dropping those a rear wheel can no longer reach: more than a wheelbase and
        # the widest spot (a reading window at 40 m/s) behind, or ahead (the distance
        # restarted)
        far = 2.0 * self._wheelbase_m + 40.0 * self._window_s + ROAD_SPOT_M
        _push_recent(self._front_odo[f], self._front_th[f], self._odo_m, far, theta)

    def _road_ahead(self, i: int, theta: float, floor: float) -> bool:
        """Whether rear wheel ``i``'s reading ``theta`` is the road: the front wheel of
        its side read, within the two readings' error (:meth:`_step_size`), the same
        grip at the spot where this wheel is now, one wheelbase behind it, and itself
        showed what this reading shows, a theta of ``floor`` or more (a step against
        this wheel's reference, or a reading above the band: within the error alone, a
        healthy front wheel reading 20 % high would pass for a rear wheel drifting out
        of the band, shift-164 of seed 20261232 0.33 s later). A patch of
        ice or a split of the road passes under the front wheel first and under the
        rear one ``wheelbase / v`` later; a tire fault is on one wheel alone. The spot
        is as wide as the distance covered in a reading window, ``v
        breakaway_window_s``, plus ``ROAD_SPOT_M``. (A front wheel's step cannot be
        told from the road this way without waiting for its rear wheel.)"""
        f = i - 2
        spot = self._odo_m - self._wheelbase_m
        tol = self._v_m_s * self._window_s + ROAD_SPOT_M
        ho = self._front_odo[f]
        hth = self._front_th[f]
        for k in range(len(ho)):
            th_f = hth[k]
            lo = theta if theta < th_f else th_f
            if (th_f >= floor and abs(ho[k] - spot) <= tol
                    and abs(theta - th_f) < self._step_size(lo)):
                return True
        return False

    def _set_ref(self, i: int, theta: float, t: float) -> None:
        """Make ``theta``, read at ``t``, wheel ``i``'s reference; keep it among the
        references of the last ``common_mode_hold_s``."""
        self._grip_ref[i] = theta
        self._grip_ref_t[i] = t
        _push_recent(self._ref_hist_t[i], self._ref_hist_th[i], t, self._ref_hold_s, theta)

    def _breakaway_test(self, i: int, t: float) -> None:
        """At the confirmation of wheel ``i``'s lone slip (at ``t``): a loss of grip?

        The wheel broke away at the largest bristle friction of the last
        ``breakaway_window_s``; by the bristle bound that reads
        ``theta_brk = mu_s / max |x1_meas|``. Rule 1 judges the slip only if it shows
        less grip than the wheel was known to have, on both counts:

        * ``theta_brk - theta_hat >= breakaway_dtheta_min`` (theta_hat when the slip
          began): otherwise the wheel reached its own limit on a road theta_hat was
          slightly wrong about;
        * if an earlier slip of the wheel was read (in a vehicle event too), against
          the last reading that was no step of grip, ``theta_ref`` at ``t_ref``: a
          step is ``theta_brk - theta_ref >= breakaway_dtheta_min +
          breakaway_drift_per_s (t - t_ref)``. Within the paper's disturbance model
          theta drifts at most ``tau`` per second, so a wheel unseen for a minute may
          meet a road that changed meanwhile (dry to wet); a jump is a step beyond
          that. A step does not become the reference: until theta_hat has learnt the
          new theta, the next slips are judged against the old grip, not against the
          first reading of the new one.

        The first reading of a wheel has no reference: it counts as a loss only if
        the slide test marked the slip, when the wheel has a rolling bound (it carried
        at least ``mu_s / breakaway_theta_max`` while it rolled; with the slide test
        on): otherwise rule 1 would judge theta_hat's error on a road the wheel has not
        slipped on yet (measured on the fault-free ``limit`` drives of tuning seed 1:
        3 rule-1 alarms in 60 drives on snow without this).
        A slip that fails either is ``grip_consistent``: its held samples are dropped.
        No friction measured (no torque signal): judged. Either way the reading is kept
        (``breakaway_theta``, ``breakaway_t_s``).
        """
        first = self._grip_ref[i] == math.inf  # no reading to judge this one against
        loss = self._read_grip(i, t, True)  # the reference now, unless it was a step
        if (first and loss and self._slide_limit < math.inf and not self._slide_hit[i]
                and self._roll_bound(i, t) <= self._reading_max):
            # but the wheel carried friction while it rolled, and the slide test found no
            # loss against it: the wheel reached its own limit (rule 1 would judge
            # theta_hat's error on a road it has not learnt yet)
            loss = False
        d = self._breakaway_dtheta
        lost = d <= 0.0 or (loss and self.breakaway_theta[i] - self.slip_theta_hat[i] >= d)
        if not lost:
            self._episode_judged[i] = False
            self.lone_slips["grip_consistent"] += 1
            self.grip_consistent[i] += 1
            self._drop_pending(i)

    def _flush_pending(self, i: int) -> None:
        """Rule 1 on the held samples of wheel ``i``'s lone slip, now confirmed."""
        ts = self._pending_t[i]
        rs = self._pending_r[i]
        rules = self.rules[i]
        sink = self.judged_sink
        for k in range(len(ts)):
            if sink is not None:
                sink.append((i, ts[k], rs[k]))
            if rules.judge_residual(rs[k]) > 0:
                self.alarms[(i, Rule.JUMP)] += 1
                self._note_raise(i, Rule.JUMP, "residual", rs[k],
                                 float(self.rule_params.residual_threshold_rad_s))
        self._drop_pending(i)

    def _drop_pending(self, i: int) -> None:
        self._pending_t[i].clear()
        self._pending_r[i].clear()

    def tick(self, now_s: float) -> list[FaultEvent]:
        """Check staleness at ``now_s`` (same time base as the samples)."""
        events = []
        for i, r in enumerate(self.rules):
            ev = self._transition(i, now_s, r.check_stale(now_s))
            if ev is not None:
                events.append(ev)
        return events

    def _transition(self, i: int, t: float, new: WheelState) -> FaultEvent | None:
        old = self._state[i]
        if new == old:
            return None
        self._state[i] = new
        obs = self.observers[i]
        rule = self.rules[i].active_rule()
        if new not in (WheelState.JUMP_FAULT, WheelState.SHIFT_FAULT):
            rule = Rule.NONE
        by, value, limit = self.raised_by(i, rule)
        return FaultEvent(
            t_s=t,
            wheel=i,
            old=old,
            new=new,
            rule=rule,
            theta_hat=obs.theta_hat if obs is not None else self.theta0,
            residual_rad_s=obs.residual_rad_s if obs is not None else 0.0,
            raised_by=by,
            value=value,
            threshold=limit,
        )

    def _note_raise(self, i: int, rule: Rule, by: str, value: float, limit: float) -> None:
        k = int(rule)
        self._raised_by[i][k] = by
        self._raised_value[i][k] = value
        self._raised_limit[i][k] = limit

    def raised_by(self, i: int, rule: Rule) -> tuple[str, float, float]:
        """What raised wheel ``i``'s alarm of ``rule`` last: ``(name, value, threshold)``,
        a name of :data:`~tfdaemon.core.raisers.RAISERS` with the quantity it compared and
        its threshold; ``("", nan, nan)`` if none was raised (or ``rule`` is NONE)."""
        if rule == Rule.NONE:
            return "", math.nan, math.nan
        k = int(rule)
        return self._raised_by[i][k], self._raised_value[i][k], self._raised_limit[i][k]

    # -- views ---------------------------------------------------------------

    def snapshot(self, i: int) -> WheelSnapshot:
        obs = self.observers[i]
        r = self.rules[i]
        return WheelSnapshot(
            state=self._state[i],
            rule=r.active_rule(),
            theta_hat=obs.theta_hat
            if obs is not None
            else (self._theta_restored[i] or self.theta0),
            residual_rad_s=obs.residual_rad_s if obs is not None else 0.0,
            slip_m_s=obs.x3_m_s if obs is not None else 0.0,
            samples=self.samples[i],
            last_sample_s=self.t_last[i],
            x1_meas=obs.x1_meas if obs is not None else 0.0,
            grip_bounds=obs.grip_bounds if obs is not None else 0,
            grip_consistent=self.grip_consistent[i],
            breakaway_theta=self.breakaway_theta[i],
            step_alarms=self.step_alarms[i],
            band_alarms=self.band_alarms[i],
            judged_s=self.judged_s[i],
            sensor_faults=self.sensor_faults[i],
            road_readings=self.road_readings[i],
        )

    @property
    def states(self) -> list[WheelState]:
        return list(self._state)

    def reset_alarms(self, wheel: int | None = None) -> None:
        """Clear alarms (latched included) on one wheel or all."""
        for i, r in enumerate(self.rules):
            if wheel is None or wheel == i:
                r.reset()
                self._drop_pending(i)
                self._step_run[i] = 0
                self._band_run[i] = 0
                self._gain_run[i] = 0
                self._slide_hit[i] = False

    # -- persistence (plain data; the edge writes it atomically) ---------------

    def export_state(self, wall_offset_s: float | None = None) -> dict[str, Any]:
        """Learned state worth keeping across restarts: theta_hat and raised alarms,
        and, given ``wall_offset_s`` (wall clock minus this engine's time base [s]),
        the grip readings (:meth:`_grip_state`)."""
        wheels: dict[str, dict[str, Any]] = {}
        for i, name in enumerate(WHEELS):
            snap = self.snapshot(i)
            r = self.rules[i]
            wheels[name] = {
                "theta_hat": snap.theta_hat,
                "jump_active": r.jump_active,
                "shift_active": r.shift_active,
                "alarms_jump": self.alarms[(i, Rule.JUMP)],
                "alarms_shift": self.alarms[(i, Rule.SHIFT)],
                "radius_log": self._radius_c[i],
            }
            if wall_offset_s is not None and math.isfinite(wall_offset_s):
                wheels[name]["grip"] = self._grip_state(i, wall_offset_s)
        return {"version": 1, "theta_bar": self.band.theta_bar,
                "radius_learned_s": self.radius_learned_s, "wheels": wheels}

    def _grip_state(self, i: int, wall_offset_s: float) -> dict[str, Any]:
        """Wheel ``i``'s grip readings for the state file: the reference of its next
        slip (``ref_theta`` read at ``ref_t_wall_s``), its last reading (``last_theta``
        at ``last_t_wall_s``), its rolling bound (``roll_theta`` carried at
        ``roll_t_wall_s``; the slide test ages it from then) and the readings in a row
        of the step, gain and band tests. Times are wall-clock [s] (this time base plus
        ``wall_offset_s``): the time base of the next process is another. None: no such
        reading."""

        def reading(theta: float, t: float) -> tuple[float | None, float | None]:
            if math.isfinite(theta) and math.isfinite(t):
                return theta, t + wall_offset_s
            return None, None

        ref, ref_t = reading(self._grip_ref[i], self._grip_ref_t[i])
        last, last_t = reading(self.breakaway_theta[i], self.breakaway_t_s[i])
        roll, roll_t = reading(self.roll_bound_theta[i], self.roll_bound_t_s[i])
        return {
            "roll_theta": roll,
            "roll_t_wall_s": roll_t,
            "ref_theta": ref,
            "ref_t_wall_s": ref_t,
            "last_theta": last,
            "last_t_wall_s": last_t,
            "step_run": self._step_run[i],
            "gain_run": self._gain_run[i],
            "band_run": self._band_run[i],
        }

    def restore_state(
        self,
        data: dict[str, Any],
        wall_offset_s: float | None = None,
        now_s: float | None = None,
    ) -> list[str]:
        """Restore :meth:`export_state` output; returns problems found (ignored parts).

        Only latched alarms are restored as raised: a non-latched alarm must be
        confirmed again by new samples. Given ``wall_offset_s`` (wall clock minus this
        engine's time base [s]) and ``now_s`` (the time base now), the grip readings
        are restored too (:meth:`_restore_grip`), so the next slip of each wheel is
        judged as the process that wrote them would have judged it.
        """
        problems: list[str] = []
        if not isinstance(data, dict) or data.get("version") != 1:
            return ["state: unknown format or version; ignored"]
        wheels = data.get("wheels")
        if not isinstance(wheels, dict):
            return ["state.wheels: missing; ignored"]
        for i, name in enumerate(WHEELS):
            w = wheels.get(name)
            if not isinstance(w, dict):
                problems.append(f"state.wheels.{name}: missing")
                continue
            th = w.get("theta_hat")
            if isinstance(th, (int, float)) and math.isfinite(th):
                self._theta_restored[i] = min(
                    max(float(th), self.model.theta_min), self.model.theta_max
                )
            elif th is not None:  # absent: none learnt (a new tire), start from theta0
                problems.append(f"state.wheels.{name}.theta_hat: not a finite number")
            for rule, key in ((Rule.JUMP, "alarms_jump"), (Rule.SHIFT, "alarms_shift")):
                n = w.get(key, 0)
                if isinstance(n, int) and n >= 0:
                    self.alarms[(i, rule)] = n
            if self.rule_params.latch:
                r = self.rules[i]
                r.jump_active = bool(w.get("jump_active", False))
                r.shift_active = bool(w.get("shift_active", False))
                for rule, active in ((Rule.JUMP, r.jump_active), (Rule.SHIFT, r.shift_active)):
                    if active:
                        self._note_raise(i, rule, "restored", math.nan, math.nan)
                self._state[i] = (
                    r.state(0.0) if (r.jump_active or r.shift_active) else self._state[i]
                )
            g = w.get("grip")
            if g is not None and wall_offset_s is not None and now_s is not None:
                problems.extend(self._restore_grip(i, g, wall_offset_s, now_s))
            c: Any = w.get("radius_log")
            if is_number(c) and math.isfinite(float(c)) and abs(float(c)) <= RADIUS_LOG_MAX:
                self._radius_c[i] = float(c)
            elif c is not None:  # absent: none learnt (a new tire, an older state file)
                problems.append(f"state.wheels.{name}.radius_log: not a log radius within "
                                f"+-{RADIUS_LOG_MAX}; ignored")
        self._centre_radii()
        learned: Any = data.get("radius_learned_s")
        if is_number(learned) and math.isfinite(float(learned)) and float(learned) >= 0.0:
            self.radius_learned_s = float(learned)
            self._radius_unc = radius_uncertainty(self.radius_learned_s)
        return problems

    def _centre_radii(self) -> None:
        """The log radii re-centred to sum to 0 (a wheel relearning from 0), and the
        scales from them."""
        c = self._radius_c
        mean = 0.25 * (c[0] + c[1] + c[2] + c[3])
        for k in range(4):
            c[k] -= mean
        self._scale_radii()

    def _scale_radii(self) -> None:
        """``radius_scale`` from the log radii: ``exp(c_i)``."""
        c = self._radius_c
        sc = self.radius_scale
        for k in range(4):
            sc[k] = math.exp(c[k])

    def _restore_grip(
        self, i: int, g: Any, wall_offset_s: float, now_s: float
    ) -> list[str]:
        """Restore :meth:`_grip_state` output ``g`` for wheel ``i``; returns problems.

        A reading is restored only with a finite theta > 0 (the reference: a grip
        reading, at most ``breakaway_theta_max``) and a finite time no later than
        ``now_s`` on this time base: a wall clock set back since it was written (no
        RTC at boot) would put it in the future, where no drift allowance can be
        measured, so it is dropped and the wheel starts without one (as a fresh
        daemon does). A clock set forward makes it old, and its drift allowance
        wide, as if the vehicle had been parked that long with the daemon running.
        The rows are counts >= 0.
        """
        name = WHEELS[i]
        if not isinstance(g, dict):
            return [f"state.wheels.{name}.grip: not a mapping; ignored"]
        problems: list[str] = []

        def reading(key: str, theta_max: float) -> tuple[float, float] | None:
            th_any: Any = g.get(f"{key}_theta")
            tw_any: Any = g.get(f"{key}_t_wall_s")
            if th_any is None and tw_any is None:
                return None
            th = float(th_any) if is_number(th_any) else math.nan
            tw = float(tw_any) if is_number(tw_any) else math.nan
            if not (math.isfinite(th) and math.isfinite(tw) and 0.0 < th <= theta_max):
                problems.append(f"state.wheels.{name}.grip.{key}: not a grip reading; ignored")
                return None
            t = tw - wall_offset_s
            if t > now_s:
                problems.append(
                    f"state.wheels.{name}.grip.{key}: read {t - now_s:.0f} s in the future "
                    "(the wall clock went back); ignored"
                )
                return None
            return th, t

        ref = reading("ref", self._reading_max)
        if ref is not None:
            self._grip_ref[i], self._grip_ref_t[i] = ref
        last = reading("last", math.inf)  # a reading above the ceiling is shown too
        if last is not None:
            self.breakaway_theta[i], self.breakaway_t_s[i] = last
        roll = reading("roll", math.inf)  # the rolling bound (the slide test)
        if roll is not None:
            self.roll_bound_theta[i], self.roll_bound_t_s[i] = roll
        for key, row in (("step_run", self._step_run), ("gain_run", self._gain_run),
                         ("band_run", self._band_run)):
            n = g.get(key, 0)
            if is_number(n) and isinstance(n, int) and n >= 0:
                row[i] = n
            else:
                problems.append(f"state.wheels.{name}.grip.{key}: not a count >= 0; ignored")
        return problems


def reset_state(data: dict[str, Any], wheels: list[str], new_tire: bool = False) -> list[str]:
    """Clear the latched alarms of ``wheels`` in :meth:`Engine.export_state` output, in
    place (``tfdaemon reset-alarms``); returns what was done, a line per wheel.

    The alarm totals are history and stay (Prometheus counters never go down). The
    readings in a row of the breakaway step, gain and band restart, as
    :meth:`Engine.reset_alarms` does. ``new_tire``: the wheel has another tire, so
    what was learnt of the old one goes too (theta_hat, the grip readings and its
    rolling radius): the restored engine starts that wheel from ``theta_init``, like
    a new daemon, and learns its radius anew (until it has, the excitation threshold
    allows for the radii not learnt, as on a first drive).
    """
    done: list[str] = []
    all_wheels = data.get("wheels")
    if not isinstance(all_wheels, dict):
        return done
    for name in wheels:
        w = all_wheels.get(name)
        if not isinstance(w, dict):
            done.append(f"{name}: no state")
            continue
        cleared = [rule for rule in ("jump", "shift") if w.get(f"{rule}_active") is True]
        w["jump_active"] = False
        w["shift_active"] = False
        g = w.get("grip")
        if isinstance(g, dict):
            g.update(step_run=0, gain_run=0, band_run=0)
        line = f"{name}: cleared {' and '.join(cleared)} alarm" if cleared else (
            f"{name}: no latched alarm")
        if new_tire:
            w.pop("theta_hat", None)
            w.pop("grip", None)
            w.pop("radius_log", None)
            data["radius_learned_s"] = 0.0  # (every wheel's speed is unsure again)
            line += "; theta_hat, grip readings and rolling radius dropped (new tire)"
        done.append(line)
    return done

