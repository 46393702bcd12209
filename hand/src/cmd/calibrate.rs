//! `hand calibrate`: the calibration line of a feedback servo. The channel is swept slowly up
//! and down within the limits the user gives; at each step, once the horn has settled, the
//! input's Get Position is averaged; the line reading = a + b · pulse is fitted by least squares
//! over both sweeps, its residual reported, and the dead zone (half the gap between the up and
//! the down sweep at the same pulse, in µs) with it. The result is printed as the channel's
//! `[[servo.channels]]` entry with `feedback = { input, at_min, at_max }` filled in.

use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::anyhow;
use clap::Args;
use servo_bridge::board::Board;
use servo_bridge::emulator::BoardKind;
use servo_bridge::protocol::MAESTRO_ANALOG_INPUTS;

use crate::base::failure::{runtime, usage, Failure};

#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Serial port of the board (a Maestro: the feedback is read with Get Position).
    #[arg(long)]
    pub port: String,
    /// Servo channel to sweep.
    #[arg(long)]
    pub channel: u8,
    /// Analog input the servo's potentiometer is wired to.
    #[arg(long)]
    pub input: u8,
    /// Lowest pulse of the sweep (µs): the channel's `min` in the printed table.
    #[arg(long, default_value_t = 900.0)]
    pub min: f64,
    /// Highest pulse of the sweep (µs): the channel's `max`.
    #[arg(long, default_value_t = 2100.0)]
    pub max: f64,
    /// Steps from min to max (the sweep goes up, then down through the same pulses).
    #[arg(long, default_value_t = 24)]
    pub steps: u32,
    /// Time to let the horn settle at each step before reading (s).
    #[arg(long, default_value_t = 0.3)]
    pub settle: f64,
    /// Readings averaged at each step.
    #[arg(long, default_value_t = 8)]
    pub reads: u32,
    #[arg(long, default_value_t = 115_200)]
    pub baud: u32,
    /// Also write every (pulse, reading) pair here (CSV).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// One step: the pulse, the sweep's direction and the mean reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub pulse: f64,
    pub up: bool,
    pub reading: f64,
}

/// The fitted line and how well it fits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fit {
    /// reading = a + b · pulse.
    pub a: f64,
    pub b: f64,
    /// RMS and largest |residual| (counts).
    pub rms: f64,
    pub max: f64,
    /// Half the mean gap between the up and the down sweep at the same pulse (µs).
    pub dead_zone_us: f64,
}

/// Least squares over every sample; the dead zone from the pairs of equal pulses.
pub fn fit(samples: &[Sample]) -> Option<Fit> {
    let n = samples.len() as f64;
    if samples.len() < 2 {
        return None;
    }
    let mx = samples.iter().map(|s| s.pulse).sum::<f64>() / n;
    let my = samples.iter().map(|s| s.reading).sum::<f64>() / n;
    let sxx: f64 = samples.iter().map(|s| (s.pulse - mx).powi(2)).sum();
    let sxy: f64 = samples
        .iter()
        .map(|s| (s.pulse - mx) * (s.reading - my))
        .sum();
    let b = sxy / sxx;
    let a = my - b * mx;
    if !(a.is_finite() && b.is_finite()) || b == 0.0 {
        return None;
    }
    let res: Vec<f64> = samples
        .iter()
        .map(|s| s.reading - a - b * s.pulse)
        .collect();
    let rms = (res.iter().map(|r| r * r).sum::<f64>() / n).sqrt();
    let max = res.iter().fold(0.0f64, |m, r| m.max(r.abs()));
    let gaps: Vec<f64> = samples
        .iter()
        .filter(|s| s.up)
        .filter_map(|u| {
            let d = samples.iter().find(|d| !d.up && d.pulse == u.pulse)?;
            Some((d.reading - u.reading) / b / 2.0)
        })
        .collect();
    let dead_zone_us = match gaps.len() {
        0 => 0.0,
        k => gaps.iter().sum::<f64>() / k as f64,
    };
    Some(Fit {
        a,
        b,
        rms,
        max,
        dead_zone_us,
    })
}

fn check(a: &CalibrateArgs) -> Result<(), Failure> {
    let bad = |m: String| Err(usage(anyhow!(m)));
    if !(a.min.is_finite()
        && a.max.is_finite()
        && 500.0 <= a.min
        && a.min < a.max
        && a.max <= 2500.0)
    {
        return bad(format!(
            "--min {} and --max {} must satisfy 500 ≤ min < max ≤ 2500 µs",
            a.min, a.max
        ));
    }
    if a.channel > BoardKind::Maestro.highest_channel() || a.input > MAESTRO_ANALOG_INPUTS {
        return bad(format!(
            "--channel {} / --input {}: a Maestro has channels 0 to {} and analog inputs 0 to {}",
            a.channel,
            a.input,
            BoardKind::Maestro.highest_channel(),
            MAESTRO_ANALOG_INPUTS
        ));
    }
    if !(2..=1000).contains(&a.steps) || !(1..=100).contains(&a.reads) {
        return bad("--steps must be 2 to 1000 and --reads 1 to 100".into());
    }
    if !(a.settle.is_finite() && (0.0..=10.0).contains(&a.settle)) {
        return bad(format!("--settle {} must be 0 to 10 s", a.settle));
    }
    if !BoardKind::Maestro.speaks(a.baud) {
        return bad(format!("--baud {} is not a rate a Maestro speaks", a.baud));
    }
    Ok(())
}

/// Sweep up and down, reading at each step; progress on stderr.
fn sweep(a: &CalibrateArgs, b: &mut Board) -> Result<Vec<Sample>, Failure> {
    let pulse = |i: u32| a.min + (a.max - a.min) * i as f64 / a.steps as f64;
    let order = (0..=a.steps)
        .map(|i| (i, true))
        .chain((0..a.steps).rev().map(|i| (i, false)));
    let total = 2 * a.steps + 1;
    let mut samples = Vec::with_capacity(total as usize);
    for (n, (i, up)) in order.enumerate() {
        let p = pulse(i);
        b.write_frame(&[(a.channel, p)], 20).map_err(runtime)?;
        std::thread::sleep(Duration::from_secs_f64(a.settle));
        let mut sum = 0.0;
        for _ in 0..a.reads {
            let mut r = [0u16; 1];
            if !b.positions(&[a.input], &mut r).map_err(runtime)? {
                return Err(runtime(anyhow!(
                    "{}: the board did not answer Get Position on input {} (is it a Maestro, \
                     the input set to Input in its channel settings?)",
                    a.port,
                    a.input
                )));
            }
            sum += r[0] as f64;
        }
        let reading = sum / a.reads as f64;
        eprint!(
            "\rcalibrate: step {}/{total}: {p:.1} µs → {reading:.1}   ",
            n + 1
        );
        samples.push(Sample {
            pulse: p,
            up,
            reading,
        });
    }
    eprintln!();
    Ok(samples)
}

fn write_pairs(path: &PathBuf, samples: &[Sample]) -> anyhow::Result<()> {
    let mut w = csv::Writer::from_path(path)?;
    w.write_record(["pulse_us", "sweep", "reading"])?;
    for s in samples {
        let dir = if s.up { "up" } else { "down" };
        w.write_record([s.pulse.to_string(), dir.into(), s.reading.to_string()])?;
    }
    w.flush()?;
    Ok(())
}

/// `hand calibrate`.
pub fn calibrate(a: CalibrateArgs) -> Result<(), Failure> {
    check(&a)?;
    let mut b = Board::open(BoardKind::Maestro, &a.port, a.baud)
        .map_err(|e| usage(anyhow!("cannot open serial port {}: {e}", a.port)))?;
    let samples = sweep(&a, &mut b);
    // Whatever happened, the channel is released at the end.
    let released = b.write_frame(&[(a.channel, 0.0)], 20);
    let samples = samples?;
    released.map_err(runtime)?;
    if let Some(p) = &a.out {
        write_pairs(p, &samples).map_err(|e| runtime(anyhow!("writing {}: {e}", p.display())))?;
    }
    let f = fit(&samples).ok_or_else(|| {
        runtime(anyhow!(
            "the readings do not change with the pulse: is input {} wired to channel {}'s potentiometer?",
            a.input,
            a.channel
        ))
    })?;
    let (at_min, at_max) = (f.a + f.b * a.min, f.a + f.b * a.max);
    let mut o = std::io::stdout().lock();
    let _ = writeln!(
        o,
        "fit: reading = {:.3} + {:.5} · pulse; residual rms {:.2}, max {:.2} counts; dead zone ±{:.1} µs",
        f.a, f.b, f.rms, f.max, f.dead_zone_us
    );
    let _ = writeln!(
        o,
        "\n[[servo.channels]]\nchannel = {}\nmin = {:.1}\nmax = {:.1}\nfeedback = {{ input = {}, at_min = {:.1}, at_max = {:.1} }}",
        a.channel, a.min, a.max, a.input, at_min, at_max
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Samples on a known line with a known dead zone: the fit recovers both exactly.
    #[test]
    fn fit_recovers_a_line_and_its_dead_zone() {
        let (a, b, dz) = (-575.0, 0.7, 3.0);
        let mut s = Vec::new();
        for i in 0..=10 {
            let p = 1000.0 + 100.0 * i as f64;
            s.push(Sample {
                pulse: p,
                up: true,
                reading: a + b * (p - dz),
            });
            s.push(Sample {
                pulse: p,
                up: false,
                reading: a + b * (p + dz),
            });
        }
        let f = fit(&s).unwrap();
        assert!((f.a - a).abs() < 1e-9 && (f.b - b).abs() < 1e-12, "{f:?}");
        assert!((f.dead_zone_us - dz).abs() < 1e-9, "{f:?}");
        assert!(
            (f.max - b * dz).abs() < 1e-9 && (f.rms - b * dz).abs() < 1e-9,
            "{f:?}"
        );
        assert_eq!(fit(&s[..1]), None);
        let flat: Vec<Sample> = s.iter().map(|x| Sample { reading: 5.0, ..*x }).collect();
        assert_eq!(fit(&flat), None);
    }
}
