//! The columns of each candidate effect on the prepared signals, with the settings a
//! nonlinear effect is tried at (a grid; the search keeps the one with the smallest fit
//! error), and the physical meaning of the fitted coefficients.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use crate::any_chain::AnyChain;
use crate::tanh::saturating_tanh;
use crate::zero_phase::{low_pass, low_pass_in, low_pass_pair_in};

use super::effect::Effect;
use super::fit::{Model, Term, scored_rows};
use super::signals::Signals;

/// The rig's chain for `rigid_body` and `payload`: the declared chain, and the same chain
/// carrying 1 kg at the payload's position.
#[derive(Debug, Clone)]
pub struct ChainModel {
    /// The declared chain.
    pub chain: AnyChain,
    /// The chain with 1 kg added at `[model.payload]`, when the rig declares a payload
    /// position.
    pub unit_payload: Option<AnyChain>,
}

/// A term's columns, shared between the models it is in.
type Columns = Arc<Vec<Vec<f64>>>;

/// The chain's torque of every joint at every row of one motion, for the declared chain
/// and the one carrying 1 kg at the payload's position: computed when first asked for. One
/// pass of Newton-Euler gives every joint's torque, so the diagnoses of the joints of one
/// record share it.
#[derive(Debug, Default)]
pub(crate) struct ChainPass {
    bare: OnceLock<Vec<Vec<f64>>>,
    unit: OnceLock<Option<Vec<Vec<f64>>>>,
}

impl ChainPass {
    fn bare(&self, signals: &Signals, chain: &ChainModel) -> &[Vec<f64>] {
        self.bare
            .get_or_init(|| chain_torques(signals, &chain.chain))
    }

    fn unit(&self, signals: &Signals, chain: &ChainModel) -> Option<&[Vec<f64>]> {
        self.unit
            .get_or_init(|| {
                chain
                    .unit_payload
                    .as_ref()
                    .map(|u| chain_torques(signals, u))
            })
            .as_deref()
    }
}

/// Column factory on one prepared data set. It keeps what it builds for the rounds to come:
/// a candidate's columns at a setting are the same in every round.
pub(crate) struct Library<'a> {
    signals: Signals,
    joint: usize,
    chain: Option<&'a ChainModel>,
    /// The chain's torques of every joint, shared with the other joints' libraries.
    pass: Arc<ChainPass>,
    /// A speed above which the joint counts as moving: 5 % of the fit part's range of
    /// positions per second.
    pub moving_speed: f64,
    /// RMS of the fit part's velocity: the scale of the velocity settings' grids.
    velocity_scale: f64,
    /// The chain's torque of the target joint, and that of 1 kg at the payload's position:
    /// taken from `pass` when first asked for.
    rigid_body: OnceLock<Option<Vec<f64>>>,
    payload: OnceLock<Option<Vec<f64>>>,
    /// The two chains' torques with their slopes in the target joint's `q`, `dq`, `ddq`,
    /// for [`Library::corrected`].
    chain_slopes: OnceLock<Option<[ChainSlopes; 2]>>,
    /// The fit part's range of positions.
    position_range: f64,
    /// The wavenumbers a position ripple is tried at, when first asked for (a library
    /// corrected for a play may never be).
    ripple_grid: OnceLock<Vec<f64>>,
    /// The position's white-noise level, record by record, for the plays' corrections.
    position_noise: OnceLock<Vec<f64>>,
    /// The fit part's rows clear of the filter's edges.
    kept_fit_rows: Arc<Vec<usize>>,
    /// The filtered columns of the effects without a setting, by [`Effect::preference`]:
    /// the same for every model they are added to, so filtered once.
    filtered: [OnceLock<Result<Columns, String>>; Effect::ALL.len()],
    /// The filtered columns of the effects with a setting, by [`Effect::preference`], the
    /// setting's bits and, for a Stribeck term, those of the model's Coulomb smoothing
    /// velocity (its columns depend on it).
    at_setting: Mutex<HashMap<(usize, u64, u64), Columns>>,
    /// The same on the rows a model delayed by the last key's samples fits and scores.
    scored_at_setting: Mutex<HashMap<(usize, u64, u64, usize), Columns>>,
    /// The libraries on these signals corrected for each play before the position sensor
    /// tried, by the play's bits.
    plays: Mutex<HashMap<u64, Arc<Library<'a>>>>,
}

/// The setting a nonlinear effect's columns are built at, and the grid it is searched on
/// before a local refinement (golden section on its logarithm).
pub(crate) struct Setting {
    pub name: &'static str,
    pub grid: Vec<f64>,
}

impl<'a> Library<'a> {
    /// The library of joint `joint` on `signals`; `pass` holds (or will hold) the chain's
    /// torques on these signals' motion.
    pub fn new(
        signals: &Signals,
        joint: usize,
        chain: Option<&'a ChainModel>,
        pass: Arc<ChainPass>,
    ) -> Library<'a> {
        let kept_fit_rows = (0..signals.holdout_from)
            .filter(|&r| signals.is_kept(r))
            .collect();
        Library::with_rows(signals, joint, chain, pass, Arc::new(kept_fit_rows))
    }

    /// [`Library::new`] with the fit part's kept rows given (those of signals with the same
    /// records and edges).
    fn with_rows(
        signals: &Signals,
        joint: usize,
        chain: Option<&'a ChainModel>,
        pass: Arc<ChainPass>,
        kept_fit_rows: Arc<Vec<usize>>,
    ) -> Library<'a> {
        let fit_rows = || kept_fit_rows.iter().copied();
        let (lo, hi) = fit_rows()
            .map(|r| signals.q[joint][r])
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        let moving_speed = (0.05 * (hi - lo)).max(1e-12);
        let square_speeds: f64 = fit_rows().map(|r| signals.dq[joint][r].powi(2)).sum();
        let velocity_scale = (square_speeds / kept_fit_rows.len().max(1) as f64)
            .sqrt()
            .max(1e-12);
        Library {
            signals: signals.clone(),
            joint,
            chain,
            pass,
            moving_speed,
            velocity_scale,
            rigid_body: OnceLock::new(),
            payload: OnceLock::new(),
            chain_slopes: OnceLock::new(),
            position_range: hi - lo,
            ripple_grid: OnceLock::new(),
            position_noise: OnceLock::new(),
            kept_fit_rows,
            filtered: Default::default(),
            at_setting: Mutex::default(),
            scored_at_setting: Mutex::default(),
            plays: Mutex::default(),
        }
    }

    fn rigid_body_column(&self) -> Option<&Vec<f64>> {
        self.rigid_body
            .get_or_init(|| {
                self.chain
                    .map(|c| self.pass.bare(&self.signals, c)[self.joint].clone())
            })
            .as_ref()
    }

    fn payload_column(&self) -> Option<&Vec<f64>> {
        self.payload
            .get_or_init(|| {
                let c = self.chain?;
                let loaded = &self.pass.unit(&self.signals, c)?[self.joint];
                let bare = self.rigid_body_column()?;
                Some(loaded.iter().zip(bare).map(|(l, b)| l - b).collect())
            })
            .as_ref()
    }

    /// The signals the library builds on.
    pub fn signals(&self) -> &Signals {
        &self.signals
    }

    /// The library on these signals corrected for a play of `play` before the target
    /// joint's position sensor ([`Signals::with_play`]), built once per play.
    pub fn with_play(&self, play: f64) -> Arc<Library<'a>> {
        if let Some(l) = self.plays.lock().expect("unpoisoned").get(&play.to_bits()) {
            return l.clone();
        }
        let noise = self
            .position_noise
            .get_or_init(|| self.signals.raw_position_noise(self.joint));
        let corrected = Arc::new(self.corrected(&self.signals.with_play(self.joint, play, noise)));
        self.plays
            .lock()
            .expect("unpoisoned")
            .insert(play.to_bits(), corrected.clone());
        corrected
    }

    /// A library on `corrected`: these signals with the target joint's position, velocity
    /// and acceleration changed a little (by a play's correction). The chain's columns are
    /// this library's moved along their slopes in the target joint's motion, instead of a
    /// new pass of Newton-Euler over every row for each play tried.
    fn corrected(&self, corrected: &Signals) -> Library<'a> {
        // The chain's columns are set below: no pass of Newton-Euler on the corrected motion.
        let new = Library::with_rows(
            corrected,
            self.joint,
            self.chain,
            Arc::default(),
            Arc::clone(&self.kept_fit_rows),
        );
        if let Some(Some([bare, unit])) = self.chain.map(|_| self.slopes()) {
            let j = self.joint;
            let moved = |c: &ChainSlopes| -> Vec<f64> {
                (0..corrected.len())
                    .map(|r| {
                        c.value[r]
                            + c.d_q[r] * (corrected.q[j][r] - self.signals.q[j][r])
                            + c.d_dq[r] * (corrected.dq[j][r] - self.signals.dq[j][r])
                            + c.d_ddq[r] * (corrected.ddq[j][r] - self.signals.ddq[j][r])
                    })
                    .collect()
            };
            let bare_column = moved(bare);
            let payload = (!unit.value.is_empty()).then(|| {
                moved(unit)
                    .iter()
                    .zip(&bare_column)
                    .map(|(l, b)| l - b)
                    .collect()
            });
            let _ = new.payload.set(payload);
            let _ = new.rigid_body.set(Some(bare_column));
        }
        new
    }

    fn slopes(&self) -> Option<&[ChainSlopes; 2]> {
        self.chain_slopes
            .get_or_init(|| {
                let c = self.chain?;
                let bare = ChainSlopes::of(
                    &self.signals,
                    self.joint,
                    &c.chain,
                    self.rigid_body_column()?.clone(),
                );
                let unit = c.unit_payload.as_ref().map(|u| {
                    let value = self
                        .pass
                        .unit(&self.signals, c)
                        .map_or_else(Vec::new, |t| t[self.joint].clone());
                    ChainSlopes::of(&self.signals, self.joint, u, value)
                });
                Some([bare, unit.unwrap_or_default()])
            })
            .as_ref()
    }

    /// The target's joint and the rig's chain the library was built with.
    pub fn joint_and_chain(&self) -> (usize, Option<&'a ChainModel>) {
        (self.joint, self.chain)
    }

    /// The setting grid of a play before the position sensor: from 0.1 % to 13 % of the fit
    /// part's range of positions, doubling.
    pub fn play_grid(&self) -> Vec<f64> {
        let range = self.moving_speed / 0.05;
        (0..8).map(|k| range * 1e-3 * 2f64.powi(k)).collect()
    }

    /// Fraction of the fit rows at which the joint moves faster than `moving_speed`.
    pub fn moving_fraction(&self) -> f64 {
        let s = &self.signals;
        let rows = &self.kept_fit_rows;
        let moving = rows
            .iter()
            .filter(|&&r| s.dq[self.joint][r].abs() > self.moving_speed)
            .count();
        moving as f64 / rows.len().max(1) as f64
    }

    /// RMS of `target - prediction` over the fit rows where the joint rests: slower than a
    /// tenth of `moving_speed`, not on its way into or out of a stop. Rows without a
    /// prediction are left out.
    pub fn rms_error_at_rest(&self, prediction: &[f64]) -> f64 {
        let s = &self.signals;
        let (mut sum, mut n) = (0.0, 0usize);
        for &r in self.kept_fit_rows.iter() {
            let error = s.target[r] - prediction[r];
            if s.dq[self.joint][r].abs() < 0.1 * self.moving_speed && error.is_finite() {
                sum += error * error;
                n += 1;
            }
        }
        (sum / n.max(1) as f64).sqrt()
    }

    /// The setting of `effect`'s columns, for the effects that have one.
    pub fn setting(&self, effect: Effect) -> Option<Setting> {
        let speeds = |from: i32, to: i32| -> Vec<f64> {
            (from..=to)
                .map(|k| self.velocity_scale * 2f64.powi(k))
                .collect()
        };
        match effect {
            Effect::CoulombFriction => Some(Setting {
                name: "smoothing_velocity",
                grid: speeds(-10, -1),
            }),
            Effect::Stribeck => Some(Setting {
                name: "stribeck_velocity",
                grid: speeds(-7, 1),
            }),
            Effect::Backlash => Some(Setting {
                name: "switch_velocity",
                grid: speeds(-8, -1),
            }),
            Effect::PositionRipple => Some(Setting {
                name: "k",
                grid: self
                    .ripple_grid
                    .get_or_init(|| ripple_grid(&self.signals, self.joint, self.position_range))
                    .clone(),
            }),
            _ => None,
        }
    }

    /// Filters the single columns of the effects among `effects` that have no setting, two
    /// at a time, into the memory [`Library::term_at`] takes them from: a model rebuilt on
    /// corrected signals (a play tried) needs all its terms' columns at once.
    pub fn remember_filtered(&self, effects: &[Effect], model: &Model) {
        let (Some(fc), [only]) = (self.signals.cutoff_hz, self.signals.segments.as_slice()) else {
            return;
        };
        if only.len() != self.signals.len() {
            return;
        }
        let single = |e: &Effect| -> Option<(Effect, Vec<f64>)> {
            if *e == Effect::Gain
                || self.setting(*e).is_some()
                || self.filtered[e.preference()].get().is_some()
            {
                return None;
            }
            match self.columns(*e, model, f64::NAN) {
                Ok(mut c) if c.len() == 1 => Some((*e, c.remove(0))),
                _ => None,
            }
        };
        let todo: Vec<(Effect, Vec<f64>)> = effects.iter().filter_map(single).collect();
        let mut pair = Vec::new();
        for two in todo.chunks_exact(2) {
            let [(a, x), (b, y)] = two else { continue };
            let pair = low_pass_pair_in(x, y, fc, self.signals.rate_hz, &mut pair);
            for (lane, effect) in [(0, a), (1, b)] {
                let column = pair.iter().map(|p| p[lane]).collect();
                let _ = self.filtered[effect.preference()].set(Ok(Arc::new(vec![column])));
            }
        }
    }

    /// The term of `effect` with its setting at `value` (ignored without a setting).
    ///
    /// When the record was filtered, every column goes through the same zero-phase filter
    /// as the target ("parallel filtering"): the filtered target is then exactly the model
    /// of filtered columns, also for a nonlinear column like a Coulomb switch, whose filtered
    /// target is a smoothed step and not a switch of the filtered velocity. A gain's column
    /// is made of filtered columns already.
    pub fn term_at(&self, effect: Effect, model: &Model, value: f64) -> Result<Term, String> {
        let columns = if effect == Effect::Gain {
            Arc::new(self.built(effect, model, value)?)
        } else if self.setting(effect).is_some() {
            let key = self.setting_key(effect, model, value);
            remembered(&self.at_setting, key, || self.built(effect, model, value))?
        } else {
            if effect == Effect::Misalignment && !model.has(Effect::Gravity) {
                return Err("needs gravity in the model: it tilts the gravity term".into());
            }
            self.filtered[effect.preference()]
                .get_or_init(|| self.built(effect, model, value).map(Arc::new))
                .clone()?
        };
        let settings = match self.setting(effect) {
            Some(s) => vec![(s.name, value)],
            None => Vec::new(),
        };
        Ok(Term {
            effect,
            columns,
            settings,
            fixed: None,
            scored_only: None,
        })
    }

    /// The term of `effect`, which has a setting, at `value`, its columns only on the rows
    /// `model` (with its delay) fits and scores: built at every row and filtered, then
    /// sampled, so the values are those of [`Library::term_at`].
    pub fn scored_term_at(
        &self,
        effect: Effect,
        model: &Model,
        value: f64,
    ) -> Result<Term, String> {
        let setting = self.setting(effect).expect("an effect with a setting");
        let (a, b, c) = self.setting_key(effect, model, value);
        let d = model.delay;
        let columns = remembered(&self.scored_at_setting, (a, b, c, d), || {
            Ok(self
                .built_scored(effect, model, &[value], d)?
                .pop()
                .expect("one value's columns"))
        })?;
        Ok(Term {
            effect,
            columns,
            settings: vec![(setting.name, value)],
            fixed: None,
            scored_only: Some(d),
        })
    }

    /// What the columns of `effect` at `value` depend on besides the signals: the effect,
    /// the setting and, for a Stribeck term, the model's Coulomb smoothing velocity.
    fn setting_key(&self, effect: Effect, model: &Model, value: f64) -> (usize, u64, u64) {
        let coulomb = match effect {
            Effect::Stribeck => self.coulomb_velocity(model).to_bits(),
            _ => 0,
        };
        (effect.preference(), value.to_bits(), coulomb)
    }

    /// The columns of `effect` at `value`, through the filter, a ripple's about its mean.
    fn built(&self, effect: Effect, model: &Model, value: f64) -> Result<Vec<Vec<f64>>, String> {
        let mut columns = self.columns(effect, model, value)?;
        if let Some(fc) = self.signals.cutoff_hz
            && effect != Effect::Gain
        {
            for c in &mut columns {
                *c = self.filtered(c, fc);
            }
        }
        if effect == Effect::PositionRipple {
            // About its mean on the fit part: over a range that holds no whole number of
            // periods a ripple has a mean, which is the offset's, not the ripple's.
            let rows = &self.kept_fit_rows;
            for c in &mut columns {
                let mean = rows.iter().map(|&r| c[r]).sum::<f64>() / rows.len().max(1) as f64;
                c.iter_mut().for_each(|v| *v -= mean);
            }
        }
        Ok(columns)
    }

    /// Builds the columns of `effect`, which has a setting, at each of `values` on the rows
    /// `model` (with its delay) fits and scores, as [`Library::scored_term_at`] will ask
    /// for them: a grid's settings built together filter their columns two at a time.
    pub fn remember_scored(
        &self,
        effect: Effect,
        model: &Model,
        values: &[f64],
    ) -> Result<(), String> {
        let d = model.delay;
        let key = |v: f64| {
            let (a, b, c) = self.setting_key(effect, model, v);
            (a, b, c, d)
        };
        let missing: Vec<f64> = {
            let memory = self.scored_at_setting.lock().expect("unpoisoned");
            values
                .iter()
                .copied()
                .filter(|v| !memory.contains_key(&key(*v)))
                .collect()
        };
        let built = self.built_scored(effect, model, &missing, d)?;
        let mut memory = self.scored_at_setting.lock().expect("unpoisoned");
        for (v, columns) in missing.into_iter().zip(built) {
            memory.entry(key(v)).or_insert_with(|| Arc::new(columns));
        }
        Ok(())
    }

    /// [`Library::built`] at each of `values` on the rows a model delayed by `d` samples
    /// fits and scores. For one record, the columns are built and filtered two at a time in
    /// kept buffers ([`with_scratch`]: trying many settings does not allocate a full-rate
    /// column for each; a pair shares one pass of the filter) and sampled there.
    fn built_scored(
        &self,
        effect: Effect,
        model: &Model,
        values: &[f64],
        d: usize,
    ) -> Result<Vec<Vec<Vec<f64>>>, String> {
        let s = &self.signals;
        let (fit_rows, holdout_rows) = scored_rows(s, d);
        let sample = |c: &dyn Fn(usize) -> f64, mean: f64| -> Vec<f64> {
            fit_rows
                .iter()
                .chain(&holdout_rows)
                .map(|&r| c(r - d) - mean)
                .collect()
        };
        let one_record = matches!(s.segments.as_slice(), [only] if only.len() == s.len());
        let (Some(fc), true) = (s.cutoff_hz, one_record) else {
            return values
                .iter()
                .map(|&v| {
                    let full = self.built(effect, model, v)?;
                    Ok(full.iter().map(|c| sample(&|r| c[r], 0.0)).collect())
                })
                .collect();
        };
        // As in `built`.
        let mean = |c: &dyn Fn(usize) -> f64| {
            if effect == Effect::PositionRipple {
                let rows = &self.kept_fit_rows;
                rows.iter().map(|&r| c(r)).sum::<f64>() / rows.len().max(1) as f64
            } else {
                0.0
            }
        };
        // Every value's columns in order, two at a time: a ripple's sine and cosine, or
        // the single columns of two settings.
        let count = setting_columns(effect);
        let columns: Vec<(usize, usize)> = (0..values.len())
            .flat_map(|v| (0..count).map(move |c| (v, c)))
            .collect();
        let mut out: Vec<Vec<Vec<f64>>> = vec![Vec::with_capacity(count); values.len()];
        with_scratch(|Scratch { raw, filtered }| {
            for pair in columns.chunks(2) {
                for (slot, &(v, c)) in pair.iter().enumerate() {
                    if c == 0 {
                        // Every row is written: the records cover them all.
                        for r in &mut raw[slot..slot + count] {
                            r.resize(s.len(), 0.0);
                        }
                        self.setting_columns_into(
                            effect,
                            model,
                            values[v],
                            &mut raw[slot..slot + count],
                        );
                    }
                }
                if let [(v, _)] = pair {
                    let [column, buffer] = raw;
                    let single = low_pass_in(column, fc, s.rate_hz, buffer);
                    let at = |r: usize| single[r];
                    out[*v].push(sample(&at, mean(&at)));
                    continue;
                }
                let filtered = low_pass_pair_in(&raw[0], &raw[1], fc, s.rate_hz, filtered);
                for (lane, &(v, _)) in pair.iter().enumerate() {
                    let at = |r: usize| filtered[r][lane];
                    out[v].push(sample(&at, mean(&at)));
                }
            }
        });
        Ok(out)
    }

    /// `x` through the records' zero-phase filter, record by record.
    fn filtered(&self, x: &[f64], cutoff_hz: f64) -> Vec<f64> {
        if let [only] = self.signals.segments.as_slice()
            && only.len() == x.len()
        {
            return low_pass(x, cutoff_hz, self.signals.rate_hz);
        }
        let mut out = Vec::with_capacity(x.len());
        for segment in &self.signals.segments {
            out.extend(low_pass(
                &x[segment.clone()],
                cutoff_hz,
                self.signals.rate_hz,
            ));
        }
        out
    }

    fn columns(&self, effect: Effect, model: &Model, value: f64) -> Result<Vec<Vec<f64>>, String> {
        let s = &self.signals;
        let q = &s.q[self.joint];
        let dq = &s.dq[self.joint];
        let ddq = &s.ddq[self.joint];
        fn map(x: &[f64], f: impl Fn(f64) -> f64) -> Vec<f64> {
            x.iter().map(|v| f(*v)).collect()
        }
        Ok(match effect {
            Effect::Inertia => vec![ddq.to_vec()],
            Effect::Gravity => vec![map(q, f64::cos)],
            Effect::ViscousFriction => vec![dq.to_vec()],
            Effect::Offset => vec![vec![1.0; s.len()]],
            Effect::Spring => vec![q.to_vec()],
            Effect::Backlash | Effect::CoulombFriction | Effect::Stribeck => {
                let mut c = [vec![0.0; s.len()]];
                self.setting_columns_into(effect, model, value, &mut c);
                c.into()
            }
            Effect::Misalignment => {
                if !model.has(Effect::Gravity) {
                    return Err("needs gravity in the model: it tilts the gravity term".into());
                }
                vec![map(q, f64::sin)]
            }
            Effect::RigidBody => match self.rigid_body_column() {
                Some(column) => vec![column.clone()],
                None => return Err("needs the rig's chain (`rig` in the spec)".into()),
            },
            Effect::Payload => match (self.payload_column(), self.chain) {
                (Some(column), _) => vec![column.clone()],
                (None, Some(_)) => {
                    return Err("needs a payload position in the rig's [model.payload]".into());
                }
                (_, None) => return Err("needs the rig's chain (`rig` in the spec)".into()),
            },
            Effect::Gain => {
                let fixed = model.fixed_prediction(s.len());
                if fixed.iter().all(|v| *v == 0.0) {
                    return Err("the model has no part with known parameters to scale \
                                (declare rigid_body, or give [fixed] values)"
                        .into());
                }
                vec![fixed]
            }
            Effect::PositionRipple => {
                let mut c = [vec![0.0; s.len()], vec![0.0; s.len()]];
                self.setting_columns_into(effect, model, value, &mut c);
                c.into()
            }
            Effect::TimeDelay => Vec::new(),
        })
    }

    /// The columns of `effect`, one with a setting, at `value` into `out` (one slice per
    /// column, [`setting_columns`] of them, one value per row): the search tries many
    /// settings, and a buffer kept for them spares a full-rate allocation each.
    fn setting_columns_into(
        &self,
        effect: Effect,
        model: &Model,
        value: f64,
        out: &mut [Vec<f64>],
    ) {
        let s = &self.signals;
        let dq = &s.dq[self.joint];
        fn each(out: &mut [f64], dq: &[f64], f: impl Fn(f64) -> f64) {
            out.iter_mut().zip(dq).for_each(|(o, v)| *o = f(*v));
        }
        match (effect, out) {
            (Effect::Backlash, [direction]) => {
                for segment in &s.segments {
                    let mut last = 0.0;
                    for r in segment.clone() {
                        if dq[r].abs() > value {
                            last = dq[r].signum();
                        }
                        direction[r] = last;
                    }
                }
            }
            (Effect::CoulombFriction, [c]) => {
                let per_value = value.recip();
                each(c, dq, |v| saturating_tanh(v * per_value));
            }
            (Effect::Stribeck, [c]) => {
                let (per_value, per_eps) = (value.recip(), self.coulomb_velocity(model).recip());
                each(c, dq, |v| {
                    let x = v * per_value;
                    // exp(-x^2) is 0 in f64 beyond |x| = 27.3.
                    if x.abs() > 28.0 {
                        0.0
                    } else {
                        (-x.powi(2)).exp() * saturating_tanh(v * per_eps)
                    }
                });
            }
            (Effect::PositionRipple, [sin, cos]) => {
                sin_cos_along(&s.q[self.joint], value, sin, cos)
            }
            (effect, out) => unreachable!("{effect} has no setting with {} columns", out.len()),
        }
    }

    /// The smoothing velocity of the model's Coulomb term, which a Stribeck term shares (a
    /// 64th of the velocity's RMS without one).
    fn coulomb_velocity(&self, model: &Model) -> f64 {
        model
            .terms
            .iter()
            .find(|t| t.effect == Effect::CoulombFriction)
            .and_then(|t| t.settings.first().map(|s| s.1))
            .unwrap_or(self.velocity_scale / 64.0)
    }
}

/// The columns under `key` in `memory`, built by `build` the first time.
fn remembered<K: std::hash::Hash + Eq>(
    memory: &Mutex<HashMap<K, Columns>>,
    key: K,
    build: impl FnOnce() -> Result<Vec<Vec<f64>>, String>,
) -> Result<Columns, String> {
    if let Some(c) = memory.lock().expect("unpoisoned").get(&key) {
        return Ok(c.clone());
    }
    // Built unlocked: another effect's thread may use the memory meanwhile (no two
    // threads build the same effect's columns).
    let c = Arc::new(build()?);
    memory.lock().expect("unpoisoned").insert(key, c.clone());
    Ok(c)
}

/// Full-rate buffers for building and filtering a pair of columns.
#[derive(Default)]
struct Scratch {
    raw: [Vec<f64>; 2],
    filtered: Vec<[f64; 2]>,
}

/// `f` on a [`Scratch`] from a pool the process keeps: the buffers outlive the threads of a
/// round (fresh ones for every setting tried cost more in page faults than the building).
fn with_scratch<R>(f: impl FnOnce(&mut Scratch) -> R) -> R {
    static POOL: Mutex<Vec<Scratch>> = Mutex::new(Vec::new());
    let mut scratch = POOL.lock().expect("unpoisoned").pop().unwrap_or_default();
    let out = f(&mut scratch);
    POOL.lock().expect("unpoisoned").push(scratch);
    out
}

/// How many columns an effect with a setting has.
fn setting_columns(effect: Effect) -> usize {
    if effect == Effect::PositionRipple {
        2
    } else {
        1
    }
}

/// `sin(k q)` and `cos(k q)` along a smooth `q` into `sin` and `cos`: each row's phasor is
/// the previous one turned by `k (q_i - q_{i-1})`, an angle small enough on most rows for a
/// series to the 9th power (error below 1e-15 under 0.2 rad); set afresh every 64 rows and
/// wherever the step is larger, so rounding cannot pile up. Each turn waits for the one
/// before: the blocks of 64 rows of the first half and of the second are turned side by
/// side.
fn sin_cos_along(q: &[f64], k: f64, sin: &mut [f64], cos: &mut [f64]) {
    const BLOCK: usize = 64;
    let blocks = q.len().div_ceil(BLOCK);
    let half = blocks.div_ceil(2);
    let mut phasors = [(0.0, 1.0); 2];
    for b in 0..half {
        let starts = [b * BLOCK, (b + half) * BLOCK];
        for j in 0..BLOCK {
            for (phasor, start) in phasors.iter_mut().zip(starts) {
                let i = start + j;
                if i < q.len() {
                    *phasor = turned(*phasor, q, i, k, j == 0);
                    (sin[i], cos[i]) = *phasor;
                }
            }
        }
    }
}

/// The phasor `(sin, cos)` of `k q` at row `i` from that of row `i - 1` ([`sin_cos_along`]);
/// computed afresh when `fresh`.
#[inline(always)]
fn turned((s, c): (f64, f64), q: &[f64], i: usize, k: f64, fresh: bool) -> (f64, f64) {
    let turn = if fresh {
        f64::INFINITY
    } else {
        k * (q[i] - q[i - 1])
    };
    if turn.abs() > 0.2 {
        return (k * q[i]).sin_cos();
    }
    // Multiplied by the series' reciprocal factorial ratios: a division each would cost
    // several times the rest of the row.
    const SIN: [f64; 4] = [1.0 / 6.0, 1.0 / 20.0, 1.0 / 42.0, 1.0 / 72.0];
    const COS: [f64; 5] = [0.5, 1.0 / 12.0, 1.0 / 30.0, 1.0 / 56.0, 1.0 / 90.0];
    let t2 = turn * turn;
    let ds = turn
        * (1.0 - t2 * SIN[0] * (1.0 - t2 * SIN[1] * (1.0 - t2 * SIN[2] * (1.0 - t2 * SIN[3]))));
    let dc = 1.0
        - t2 * COS[0]
            * (1.0 - t2 * COS[1] * (1.0 - t2 * COS[2] * (1.0 - t2 * COS[3] * (1.0 - t2 * COS[4]))));
    (s * dc + c * ds, c * dc - s * ds)
}

/// Ripple wavenumbers `k` (per unit of position): from two periods over the fit part's
/// `range` of positions to a period of 20 typical steps between samples, at most 40
/// values spaced by 8 % (the golden section refines the best).
fn ripple_grid(signals: &Signals, joint: usize, range: f64) -> Vec<f64> {
    let q = &signals.q[joint][..signals.holdout_from];
    let mut steps: Vec<f64> = q.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
    let typical = if steps.is_empty() {
        0.0
    } else {
        let at = steps.len() * 3 / 4;
        *steps.select_nth_unstable_by(at, f64::total_cmp).1
    };
    if range.is_nan() || range <= 0.0 {
        return Vec::new();
    }
    let k_min = 2.0 * std::f64::consts::TAU / range;
    let k_max = if typical > 0.0 {
        std::f64::consts::TAU / (20.0 * typical)
    } else {
        k_min * 50.0
    };
    let mut grid = Vec::new();
    let mut k = k_min;
    while k <= k_max && grid.len() < 40 {
        grid.push(k);
        k *= 1.08;
    }
    grid
}

/// The chain's inverse dynamics at every row: each joint's torque.
fn chain_torques(signals: &Signals, chain: &AnyChain) -> Vec<Vec<f64>> {
    let n = chain.len();
    let mut q = vec![0.0; n];
    let mut dq = vec![0.0; n];
    let mut ddq = vec![0.0; n];
    let mut torque = vec![0.0; n];
    let mut out = vec![Vec::with_capacity(signals.len()); n];
    for r in 0..signals.len() {
        for j in 0..n.min(signals.q.len()) {
            q[j] = signals.q[j][r];
            dq[j] = signals.dq[j][r];
            ddq[j] = signals.ddq[j][r];
        }
        chain.inverse_dynamics_into(&q, &dq, &ddq, &mut torque);
        for (j, series) in out.iter_mut().enumerate() {
            series.push(torque[j]);
        }
    }
    out
}

/// A chain's torque of one joint at every row and its slopes in that joint's position,
/// velocity and acceleration (central differences; exact in the acceleration). An empty
/// `value` stands for no chain.
#[derive(Debug, Clone, Default)]
struct ChainSlopes {
    value: Vec<f64>,
    d_q: Vec<f64>,
    d_dq: Vec<f64>,
    d_ddq: Vec<f64>,
}

impl ChainSlopes {
    /// The torque at every row (`value`, from the chain's pass); the slopes, which vary as
    /// smoothly as the motion, at every `signals.stride`-th row (the rows fitted) and
    /// linearly between.
    fn of(signals: &Signals, joint: usize, chain: &AnyChain, value: Vec<f64>) -> ChainSlopes {
        let n = chain.len();
        let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let (mut torque, mut bias) = (vec![0.0; n], vec![0.0; n]);
        let mut unit = vec![0.0; n];
        unit[joint] = 1.0;
        let rows = signals.len();
        let every = signals.stride.max(1);
        let (hq, hdq) = (1e-5, 1e-4);
        let mut out = ChainSlopes {
            value,
            ..ChainSlopes::default()
        };
        let mut at = Vec::new();
        let (mut d_q, mut d_dq, mut d_ddq) = (Vec::new(), Vec::new(), Vec::new());
        let mut r = 0;
        while r < rows {
            for j in 0..n.min(signals.q.len()) {
                q[j] = signals.q[j][r];
                dq[j] = signals.dq[j][r];
                ddq[j] = signals.ddq[j][r];
            }
            let (q0, v0) = (q[joint], dq[joint]);
            q[joint] = q0 + hq;
            chain.inverse_dynamics_into(&q, &dq, &ddq, &mut torque);
            let plus = torque[joint];
            q[joint] = q0 - hq;
            chain.inverse_dynamics_into(&q, &dq, &ddq, &mut torque);
            let minus = torque[joint];
            q[joint] = q0;
            d_q.push((plus - minus) / (2.0 * hq));
            // The inertial part does not depend on the velocity: only the bias differs.
            dq[joint] = v0 + hdq;
            chain.bias_into(&q, &dq, &mut bias);
            let plus = bias[joint];
            dq[joint] = v0 - hdq;
            chain.bias_into(&q, &dq, &mut bias);
            let minus = bias[joint];
            dq[joint] = v0;
            d_dq.push((plus - minus) / (2.0 * hdq));
            chain.inertial_into(&q, &unit, &mut torque);
            d_ddq.push(torque[joint]);
            at.push(r);
            r = if r + 1 == rows {
                rows
            } else {
                (r + every).min(rows - 1)
            };
        }
        let between = |samples: &[f64]| -> Vec<f64> {
            let mut k = 0;
            (0..rows)
                .map(|r| {
                    while k + 1 < at.len() && at[k + 1] <= r {
                        k += 1;
                    }
                    if k + 1 == at.len() {
                        return samples[k];
                    }
                    let w = (r - at[k]) as f64 / (at[k + 1] - at[k]) as f64;
                    samples[k] + w * (samples[k + 1] - samples[k])
                })
                .collect()
        };
        out.d_q = between(&d_q);
        out.d_dq = between(&d_dq);
        out.d_ddq = between(&d_ddq);
        out
    }
}

/// The named parameters of `effect` from its fitted coefficients `c` (held ones included)
/// and its settings; `gravity` is the model's gravity coefficient, for misalignment.
pub(crate) fn parameters(
    effect: Effect,
    c: &[f64],
    settings: &[(&'static str, f64)],
    gravity: Option<f64>,
    rate_hz: f64,
    delay: usize,
) -> Vec<(String, f64)> {
    let named = |name: &str, v: f64| (name.to_string(), v);
    let mut out: Vec<(String, f64)> = match effect {
        Effect::Inertia => vec![named("inertia", c[0])],
        Effect::Gravity => vec![named("gravity_moment", c[0])],
        Effect::RigidBody => vec![named("scale", c[0])],
        Effect::ViscousFriction => vec![named("viscous", c[0])],
        Effect::CoulombFriction => vec![named("coulomb", c[0])],
        Effect::Stribeck => vec![named("stribeck", c[0])],
        Effect::Offset => vec![named("offset", c[0])],
        Effect::Misalignment => {
            let phi = misalignment_angle(c[0], gravity.unwrap_or(0.0));
            vec![named("phi_rad", phi), named("phi_deg", phi.to_degrees())]
        }
        Effect::Payload => vec![named("mass_kg", c[0])],
        Effect::Spring => vec![named("stiffness", c[0])],
        Effect::Gain => vec![named("gain", c[0])],
        // A play before the sensor has no coefficient: its size is its setting.
        Effect::Backlash if c.is_empty() => Vec::new(),
        Effect::Backlash => vec![named("offset", c[0])],
        Effect::PositionRipple => vec![
            named("sin", c[0]),
            named("cos", c[1]),
            named("amplitude", c[0].hypot(c[1])),
        ],
        Effect::TimeDelay => vec![
            named("delay_samples", delay as f64),
            named("delay_s", delay as f64 / rate_hz),
        ],
    };
    out.extend(settings.iter().map(|(k, v)| named(k, *v)));
    out
}

/// `phi` of `G cos(q + phi) / cos(phi) = G cos(q) - G tan(phi) sin(q)` from the sine's
/// coefficient and `G`.
pub(crate) fn misalignment_angle(sine_coefficient: f64, gravity: f64) -> f64 {
    if gravity == 0.0 {
        return f64::NAN;
    }
    (-sine_coefficient / gravity).atan()
}

/// Why fitted coefficients are not physical, if they are not. `orientation` is +1 when the
/// target is the torque that drives the joint (inertia, friction and mass then enter with
/// positive coefficients) and -1 when it is the torque a load puts on it (a person's on a
/// cuff: they enter negative). A misalignment stays within 60 degrees, a sensor's play is
/// positive, a scaled prediction keeps its sign.
pub(crate) fn unphysical(
    effect: Effect,
    c: &[f64],
    gravity: Option<f64>,
    orientation: f64,
) -> Option<String> {
    let expected = |what: &str, sign: f64| {
        (c[0] * sign <= 0.0).then(|| {
            let side = if sign > 0.0 { "positive" } else { "negative" };
            format!("{what} {:.4} is not {side}", c[0])
        })
    };
    let passive = |what: &str| {
        expected(what, orientation).map(|why| {
            if orientation > 0.0 {
                why
            } else {
                format!("{why} (the target takes a load's side: its inertia is negative)")
            }
        })
    };
    match effect {
        Effect::Inertia => passive("inertia"),
        Effect::ViscousFriction => passive("viscous friction"),
        Effect::CoulombFriction => passive("Coulomb friction"),
        Effect::Stribeck => passive("the Stribeck excess"),
        Effect::Payload => passive("the payload mass"),
        Effect::RigidBody => passive("the chain's scale"),
        Effect::Backlash if c.is_empty() => None,
        Effect::Gain => (c[0] <= -1.0).then(|| format!("gain {:.4} flips the prediction", c[0])),
        Effect::Misalignment => {
            let phi = misalignment_angle(c[0], gravity.unwrap_or(0.0));
            (phi.is_nan() || phi.abs() > 60f64.to_radians())
                .then(|| format!("misalignment {:.1} deg is beyond 60 deg", phi.to_degrees()))
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::sin_cos_along;

    #[test]
    fn the_ripple_phasor_follows_sin_and_cos_of_k_q() {
        // A smooth motion with a jump (set afresh there) and a length that is no whole
        // number of blocks.
        let q: Vec<f64> = (0..10_007)
            .map(|i| 0.7 * (i as f64 * 1e-3).sin() + if i > 5000 { 0.3 } else { 0.0 })
            .collect();
        let (mut sin, mut cos) = (vec![0.0; q.len()], vec![0.0; q.len()]);
        sin_cos_along(&q, 37.0, &mut sin, &mut cos);
        for (i, v) in q.iter().enumerate() {
            let (s, c) = (37.0 * v).sin_cos();
            assert!(
                (sin[i] - s).abs() < 1e-13 && (cos[i] - c).abs() < 1e-13,
                "row {i}"
            );
        }
    }
}
