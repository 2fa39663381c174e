//! ROS time: the system clock, or `/clock` when `use_sim_time` is true, and rate loops in it.
//!
//! In simulated time a node must tick as fast as the simulator or bag runs (faster or slower
//! than real time), stand still without using the CPU while `/clock` is silent (paused
//! simulator, bag not yet playing), and start over when time jumps backwards (a bag that loops).

use std::sync::Arc;
use swan_common::Time;
use tokio::sync::watch;

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct SimState {
    /// The newest `/clock` value; `None` until the first one arrives.
    now: Option<Time>,
    /// Bumped on every backwards jump, so a sleeper that missed the jump still sees it.
    epoch: u64,
}

/// Where ROS time comes from. Cheap to clone.
#[derive(Debug, Clone)]
pub struct Clock {
    source: Source,
}

#[derive(Debug, Clone)]
enum Source {
    System,
    // The clock holds the sender too, so sleepers can never see a closed channel.
    Sim(Arc<watch::Sender<SimState>>),
}

/// The writing end of a simulated clock: the runtime feeds it from `/clock`; tests and
/// in-process loops feed it directly.
#[derive(Debug, Clone)]
pub struct SimTimeFeed {
    tx: Arc<watch::Sender<SimState>>,
}

impl SimTimeFeed {
    /// Sets simulated time to `t`; returns whether that was a jump backwards.
    pub fn set(&self, t: Time) -> bool {
        let mut jumped = false;
        self.tx.send_modify(|s| {
            if s.now.is_some_and(|prev| t < prev) {
                s.epoch += 1;
                jumped = true;
            }
            s.now = Some(t);
        });
        jumped
    }
}

/// Why a sleep ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// The clock reached the requested time; holds the time at wake-up (it may be later).
    Reached(Time),
    /// Time went backwards while sleeping (bag loop, simulator reset); holds the new time.
    JumpedBack(Time),
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RateError {
    #[error("rate {rate_hz} Hz is not usable: allowed a finite value in (0, 1e6] Hz")]
    BadRate { rate_hz: f64 },
}

fn system_now() -> Time {
    let d = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    Time::from_nanos(i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

impl Clock {
    /// Wall-clock ROS time (nanoseconds since the Unix epoch).
    pub fn system() -> Self {
        Self {
            source: Source::System,
        }
    }

    /// A simulated clock and the feed that drives it.
    pub fn simulated() -> (Self, SimTimeFeed) {
        let tx = Arc::new(watch::Sender::new(SimState::default()));
        (
            Self {
                source: Source::Sim(Arc::clone(&tx)),
            },
            SimTimeFeed { tx },
        )
    }

    pub fn is_simulated(&self) -> bool {
        matches!(self.source, Source::Sim(_))
    }

    /// The current ROS time. In simulated time, zero until the first `/clock` message, as in ROS 2.
    pub fn now(&self) -> Time {
        match &self.source {
            Source::System => system_now(),
            Source::Sim(tx) => tx.borrow().now.unwrap_or(Time::ZERO),
        }
    }

    /// Whether the clock has a time yet (always, for the system clock).
    pub fn has_time(&self) -> bool {
        match &self.source {
            Source::System => true,
            Source::Sim(tx) => tx.borrow().now.is_some(),
        }
    }

    /// Waits for the first `/clock` message (returns at once for the system clock).
    pub async fn wait_for_time(&self) -> Time {
        if let Source::Sim(tx) = &self.source {
            let mut rx = tx.subscribe();
            // The sender is owned by `self`: the channel cannot close while we wait.
            let _ = rx.wait_for(|s| s.now.is_some()).await;
        }
        self.now()
    }

    fn epoch(&self) -> u64 {
        match &self.source {
            Source::System => 0,
            Source::Sim(tx) => tx.borrow().epoch,
        }
    }

    /// Sleeps until ROS time `t`, or until time jumps backwards.
    pub async fn sleep_until(&self, t: Time) -> Wake {
        let (epoch, reference) = (self.epoch(), self.now());
        self.sleep_until_from(t, epoch, reference).await
    }

    /// Sleeps `secs` seconds of ROS time.
    pub async fn sleep(&self, secs: f64) -> Wake {
        self.sleep_until(self.now() + secs).await
    }

    /// `reference`: a time already seen; the system clock going below it counts as a jump back.
    async fn sleep_until_from(&self, t: Time, epoch: u64, reference: Time) -> Wake {
        match &self.source {
            Source::System => loop {
                let now = system_now();
                if now < reference {
                    return Wake::JumpedBack(now);
                }
                if now >= t {
                    return Wake::Reached(now);
                }
                // Monotonic sleep for the remainder; the wall clock is read again after it, so a
                // step of the system clock during the sleep is noticed, not slept through.
                let ns = u64::try_from(t.nanos - now.nanos).unwrap_or(0);
                tokio::time::sleep(std::time::Duration::from_nanos(ns)).await;
            },
            Source::Sim(tx) => {
                let mut rx = tx.subscribe();
                loop {
                    let s = *rx.borrow_and_update();
                    if s.epoch != epoch {
                        return Wake::JumpedBack(s.now.unwrap_or(Time::ZERO));
                    }
                    if let Some(now) = s.now
                        && now >= t
                    {
                        return Wake::Reached(now);
                    }
                    // Parks until the next `/clock` message: no polling while time stands still.
                    // The sender is owned by `self`, so `changed` cannot fail here.
                    let _ = rx.changed().await;
                }
            }
        }
    }

    /// A loop that ticks `rate_hz` times per second of ROS time.
    pub fn rate(&self, rate_hz: f64) -> Result<Rate, RateError> {
        if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 1e6) {
            return Err(RateError::BadRate { rate_hz });
        }
        Ok(Rate {
            clock: self.clone(),
            period_ns: ((1e9 / rate_hz).round() as i64).max(1),
            schedule: None,
        })
    }
}

/// One tick of a [`Rate`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    /// ROS time at the tick.
    pub now: Time,
    /// Whole periods skipped because the loop (or the machine) fell behind the clock.
    pub missed: u64,
    /// Time went backwards since the last tick: the schedule restarted at `now`. Nodes should
    /// drop what they buffered in the old timeline (tf, tracks, plans).
    pub jumped_back: bool,
}

#[derive(Debug, Clone, Copy)]
struct Schedule {
    next: Time,
    last: Time,
    epoch: u64,
}

/// A periodic loop in ROS time. The first tick comes at once (in simulated time, at the first
/// `/clock` message); when the loop falls behind, missed ticks are skipped, not bunched.
#[derive(Debug)]
pub struct Rate {
    clock: Clock,
    period_ns: i64,
    schedule: Option<Schedule>,
}

impl Rate {
    pub fn period_s(&self) -> f64 {
        self.period_ns as f64 * 1e-9
    }

    /// Forgets the schedule: the next tick comes at once.
    pub fn reset(&mut self) {
        self.schedule = None;
    }

    fn restart(&mut self, now: Time, jumped_back: bool) -> Tick {
        self.schedule = Some(Schedule {
            next: Time::from_nanos(now.nanos.saturating_add(self.period_ns)),
            last: now,
            epoch: self.clock.epoch(),
        });
        Tick {
            now,
            missed: 0,
            jumped_back,
        }
    }

    /// Waits for the next tick. Cancel-safe: dropping the future keeps the schedule.
    pub async fn tick(&mut self) -> Tick {
        let Some(s) = self.schedule else {
            let now = self.clock.wait_for_time().await;
            return self.restart(now, false);
        };
        match self.clock.sleep_until_from(s.next, s.epoch, s.last).await {
            Wake::JumpedBack(now) => self.restart(now, true),
            Wake::Reached(now) => {
                let late = now.nanos.saturating_sub(s.next.nanos);
                let missed = late / self.period_ns;
                let next = s
                    .next
                    .nanos
                    .saturating_add((missed + 1).saturating_mul(self.period_ns));
                self.schedule = Some(Schedule {
                    next: Time::from_nanos(next),
                    last: now,
                    epoch: s.epoch,
                });
                Tick {
                    now,
                    missed: u64::try_from(missed).unwrap_or(0),
                    jumped_back: false,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use futures::task::{ArcWake, waker};
    use std::pin::pin;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::task::{Context, Poll};

    struct CountingWaker(AtomicUsize);
    impl ArcWake for CountingWaker {
        fn wake_by_ref(me: &Arc<Self>) {
            me.0.fetch_add(1, Ordering::SeqCst);
        }
    }

    fn secs(s: f64) -> Time {
        Time::from_secs_f64(s)
    }

    /// Polls `fut` once with a waker that counts its wake-ups.
    fn poll_counting<F: std::future::Future>(
        fut: std::pin::Pin<&mut F>,
        counter: &Arc<CountingWaker>,
    ) -> Poll<F::Output> {
        let w = waker(Arc::clone(counter));
        fut.poll(&mut Context::from_waker(&w))
    }

    #[test]
    fn sim_clock_reads_zero_until_the_first_message() {
        let (clock, feed) = Clock::simulated();
        assert!(clock.is_simulated());
        assert!(!clock.has_time());
        assert_eq!(clock.now(), Time::ZERO);
        assert!(!feed.set(secs(5.0)));
        assert_eq!(clock.now(), secs(5.0));
        assert!(feed.set(secs(1.0)), "a step back is reported");
    }

    #[test]
    fn rate_follows_a_fast_sim_clock_tick_for_tick() {
        let (clock, feed) = Clock::simulated();
        let mut rate = clock.rate(10.0).expect("rate");
        let counter = Arc::new(CountingWaker(AtomicUsize::new(0)));
        {
            let mut t = pin!(rate.tick());
            assert!(
                poll_counting(t.as_mut(), &counter).is_pending(),
                "no time yet"
            );
            feed.set(secs(100.0));
            assert!(counter.0.load(Ordering::SeqCst) >= 1, "woken by /clock");
            let Poll::Ready(tick) = poll_counting(t.as_mut(), &counter) else {
                panic!("first tick at the first /clock message");
            };
            assert_eq!(tick.now, secs(100.0));
        }
        // The clock advances in 25 ms steps: ticks come at 100.1, 100.2, ... of sim time,
        // however fast the steps arrive in wall time.
        let mut stamps = Vec::new();
        let mut t_sim = 100.0;
        for _ in 0..3 {
            let mut t = pin!(rate.tick());
            loop {
                if let Poll::Ready(tick) = poll_counting(t.as_mut(), &counter) {
                    assert_eq!(tick.missed, 0);
                    assert!(!tick.jumped_back);
                    stamps.push(tick.now);
                    break;
                }
                t_sim += 0.025;
                feed.set(secs(t_sim));
            }
        }
        let want: Vec<Time> = [100.1, 100.2, 100.3].iter().map(|&s| secs(s)).collect();
        for (got, want) in stamps.iter().zip(&want) {
            assert!(
                (got.nanos - want.nanos).abs() < 1_000,
                "{got:?} vs {want:?}"
            );
        }
    }

    #[test]
    fn a_silent_clock_parks_the_loop_without_wakeups() {
        let (clock, feed) = Clock::simulated();
        feed.set(secs(1.0));
        let mut rate = clock.rate(10.0).expect("rate");
        let counter = Arc::new(CountingWaker(AtomicUsize::new(0)));
        assert!(poll_counting(pin!(rate.tick()), &counter).is_ready());
        let mut t = pin!(rate.tick());
        for _ in 0..100 {
            assert!(poll_counting(t.as_mut(), &counter).is_pending());
        }
        // A spinning sleeper would wake itself; a parked one waits for the next message.
        assert_eq!(counter.0.load(Ordering::SeqCst), 0);
        feed.set(secs(1.05));
        assert_eq!(counter.0.load(Ordering::SeqCst), 1);
        assert!(
            poll_counting(t.as_mut(), &counter).is_pending(),
            "not due yet"
        );
        feed.set(secs(1.1));
        assert!(poll_counting(t.as_mut(), &counter).is_ready());
    }

    #[test]
    fn a_jump_back_restarts_the_schedule() {
        let (clock, feed) = Clock::simulated();
        feed.set(secs(50.0));
        let mut rate = clock.rate(2.0).expect("rate");
        let counter = Arc::new(CountingWaker(AtomicUsize::new(0)));
        assert!(poll_counting(pin!(rate.tick()), &counter).is_ready());
        // The bag loops to its start while the node waits for 50.5.
        {
            let mut t = pin!(rate.tick());
            assert!(poll_counting(t.as_mut(), &counter).is_pending());
            feed.set(secs(10.0));
            let Poll::Ready(tick) = poll_counting(t.as_mut(), &counter) else {
                panic!("a jump back must end the wait, not hang until 50.5");
            };
            assert!(tick.jumped_back);
            assert_eq!(tick.now, secs(10.0));
        }
        // The schedule restarted at 10.0: the next tick is at 10.5.
        let mut t = pin!(rate.tick());
        feed.set(secs(10.4));
        assert!(poll_counting(t.as_mut(), &counter).is_pending());
        feed.set(secs(10.5));
        let Poll::Ready(tick) = poll_counting(t.as_mut(), &counter) else {
            panic!("due at 10.5");
        };
        assert!(!tick.jumped_back);
    }

    #[test]
    fn a_jump_between_ticks_is_still_seen() {
        let (clock, feed) = Clock::simulated();
        feed.set(secs(50.0));
        let mut rate = clock.rate(1.0).expect("rate");
        let counter = Arc::new(CountingWaker(AtomicUsize::new(0)));
        assert!(poll_counting(pin!(rate.tick()), &counter).is_ready());
        // Back and forward again before the loop looks: the epoch still records the jump.
        feed.set(secs(3.0));
        feed.set(secs(60.0));
        let Poll::Ready(tick) = poll_counting(pin!(rate.tick()), &counter) else {
            panic!("ready");
        };
        assert!(tick.jumped_back);
    }

    #[test]
    fn falling_behind_skips_missed_ticks() {
        let (clock, feed) = Clock::simulated();
        feed.set(secs(0.0));
        let mut rate = clock.rate(10.0).expect("rate");
        let counter = Arc::new(CountingWaker(AtomicUsize::new(0)));
        assert!(poll_counting(pin!(rate.tick()), &counter).is_ready());
        feed.set(secs(0.55));
        let Poll::Ready(tick) = poll_counting(pin!(rate.tick()), &counter) else {
            panic!("ready");
        };
        assert_eq!(tick.missed, 4, "0.1 was due; 0.2 .. 0.5 were missed");
        feed.set(secs(0.59));
        assert!(poll_counting(pin!(rate.tick()), &counter).is_pending());
        feed.set(secs(0.6));
        assert!(poll_counting(pin!(rate.tick()), &counter).is_ready());
    }

    #[test]
    fn bad_rates_are_errors() {
        let c = Clock::system();
        for r in [0.0, -1.0, f64::NAN, f64::INFINITY, 2e6] {
            assert!(c.rate(r).is_err(), "{r}");
        }
        let e = c.rate(-3.0).expect_err("negative");
        assert!(e.to_string().contains("-3"), "{e}");
    }

    #[tokio::test]
    async fn system_rate_does_not_tick_early() {
        let clock = Clock::system();
        let mut rate = clock.rate(200.0).expect("rate");
        let first = rate.tick().await;
        rate.tick().await;
        let third = rate.tick().await;
        assert!(
            third.now.nanos - first.now.nanos >= 10_000_000,
            "{first:?} {third:?}"
        );
        assert!(clock.now() >= third.now);
    }
}
