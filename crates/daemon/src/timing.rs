//! The loop's timing: fixed-size histograms of wake latency, IPC time, controller time
//! and sample age, filled every tick without allocating, summarized once a second for
//! the `/stats` channel and once at exit.
//!
//! A [`Histogram`] is log-linear, like HdrHistogram with two significant digits: values
//! below 32 ns have a bucket each, and every power of two above is split into 32 equal
//! buckets, so a bucket is at most 1/32 (3.1 %) of its values wide. Values from 2^36 ns
//! (69 s) up share the last bucket; the maximum is kept exactly. 1024 buckets of `u64`
//! are 8 KiB, allocated once, before the loop.

use standstill_log::{Percentiles, StatsRecord};

/// Buckets per power of two, as a power of two.
const SUB_BUCKET_BITS: u32 = 5;
/// Buckets per power of two.
const SUB_BUCKETS: u64 = 1 << SUB_BUCKET_BITS;
/// Powers of two covered above the exact range: up to 2^36 ns.
const OCTAVES: u64 = 36 - SUB_BUCKET_BITS as u64;
/// Buckets in a histogram.
const BUCKETS: usize = ((OCTAVES + 1) * SUB_BUCKETS) as usize;

/// A fixed-size log-linear histogram of nanosecond values.
#[derive(Clone)]
pub struct Histogram {
    counts: [u64; BUCKETS],
    count: u64,
    max: u64,
}

impl std::fmt::Debug for Histogram {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Histogram")
            .field("count", &self.count)
            .field("max", &self.max)
            .finish_non_exhaustive()
    }
}

impl Default for Histogram {
    fn default() -> Self {
        Self {
            counts: [0; BUCKETS],
            count: 0,
            max: 0,
        }
    }
}

/// The bucket of `value`.
fn bucket_of(value: u64) -> usize {
    if value < SUB_BUCKETS {
        return value as usize;
    }
    // value >= 32: its top bit is bit `e` >= 5; the next five bits pick the sub-bucket.
    let e = u64::from(63 - value.leading_zeros());
    let shift = e - u64::from(SUB_BUCKET_BITS);
    if shift >= OCTAVES {
        return BUCKETS - 1;
    }
    let sub = (value >> shift) - SUB_BUCKETS; // 0..32
    ((shift + 1) * SUB_BUCKETS + sub) as usize
}

/// The largest value of bucket `index`.
fn bucket_upper_bound(index: usize) -> u64 {
    let index = index as u64;
    if index < SUB_BUCKETS {
        return index;
    }
    let shift = index / SUB_BUCKETS - 1;
    let sub = index % SUB_BUCKETS;
    ((SUB_BUCKETS + sub + 1) << shift) - 1
}

impl Histogram {
    /// Counts one value.
    pub fn record(&mut self, value_ns: u64) {
        self.counts[bucket_of(value_ns)] += 1;
        self.count += 1;
        self.max = self.max.max(value_ns);
    }

    /// The value at quantile `q` (0 to 1): the upper bound of the bucket that holds
    /// the `ceil(q * count)`-th smallest value, never above the maximum; 0 when empty.
    pub fn quantile(&self, q: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        let rank = ((q * self.count as f64).ceil() as u64).clamp(1, self.count);
        let mut seen = 0;
        for (index, &n) in self.counts.iter().enumerate() {
            seen += n;
            if seen >= rank {
                return bucket_upper_bound(index).min(self.max);
            }
        }
        self.max
    }

    /// p50, p99, p99.9 and the maximum.
    pub fn percentiles(&self) -> Percentiles {
        Percentiles {
            count: self.count,
            p50_ns: self.quantile(0.50),
            p99_ns: self.quantile(0.99),
            p999_ns: self.quantile(0.999),
            max_ns: self.max,
        }
    }

    /// Adds every count of `other`.
    pub fn merge(&mut self, other: &Histogram) {
        for (mine, theirs) in self.counts.iter_mut().zip(&other.counts) {
            *mine += theirs;
        }
        self.count += other.count;
        self.max = self.max.max(other.max);
    }

    /// Empties it.
    pub fn clear(&mut self) {
        self.counts.fill(0);
        self.count = 0;
        self.max = 0;
    }
}

/// What one tick measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TickTiming {
    /// The tick's wake time, `CLOCK_MONOTONIC`, ns.
    pub wake_ns: u64,
    /// How late the loop woke, ns.
    pub wake_latency_ns: u64,
    /// Time in iceoryx2, ns.
    pub ipc_ns: u64,
    /// Time in the controller's step, ns.
    pub controller_ns: u64,
    /// Age of the sample at wake, ns; `None` before the first sample.
    pub sample_age_ns: Option<u64>,
    /// Deadlines skipped before this tick.
    pub missed_ticks: u32,
    /// Heap allocations the loop's thread made in the tick, outside iceoryx2's send.
    pub allocations: u64,
    /// Heap allocations inside iceoryx2's `send_copy` in the tick.
    pub send_allocations: u64,
}

/// The four histograms of one span of ticks, with its counts.
#[derive(Debug, Clone, Default)]
pub struct TimingWindow {
    /// How late the loop woke.
    pub wake_latency: Histogram,
    /// Time in iceoryx2.
    pub ipc: Histogram,
    /// Time in the controller's step.
    pub controller: Histogram,
    /// Age of the sample at wake.
    pub sample_age: Histogram,
    /// Wake time of the first tick, ns.
    pub start_ns: u64,
    /// Wake time of the last tick, ns.
    pub end_ns: u64,
    /// Ticks counted.
    pub ticks: u64,
    /// Deadlines skipped.
    pub missed_ticks: u64,
    /// Heap allocations of the loop's thread, outside iceoryx2's send.
    pub allocations: u64,
    /// Heap allocations inside iceoryx2's `send_copy`.
    pub send_allocations: u64,
}

impl TimingWindow {
    /// Counts one tick.
    pub fn record(&mut self, tick: &TickTiming) {
        if self.ticks == 0 {
            self.start_ns = tick.wake_ns;
        }
        self.end_ns = tick.wake_ns;
        self.ticks += 1;
        self.missed_ticks += u64::from(tick.missed_ticks);
        self.allocations += tick.allocations;
        self.send_allocations += tick.send_allocations;
        self.wake_latency.record(tick.wake_latency_ns);
        self.ipc.record(tick.ipc_ns);
        self.controller.record(tick.controller_ns);
        if let Some(age) = tick.sample_age_ns {
            self.sample_age.record(age);
        }
    }

    /// Adds `other`, a later span, to this one.
    pub fn merge(&mut self, other: &TimingWindow) {
        if other.ticks == 0 {
            return;
        }
        if self.ticks == 0 {
            self.start_ns = other.start_ns;
        }
        self.end_ns = other.end_ns;
        self.ticks += other.ticks;
        self.missed_ticks += other.missed_ticks;
        self.allocations += other.allocations;
        self.send_allocations += other.send_allocations;
        self.wake_latency.merge(&other.wake_latency);
        self.ipc.merge(&other.ipc);
        self.controller.merge(&other.controller);
        self.sample_age.merge(&other.sample_age);
    }

    /// Empties it.
    pub fn clear(&mut self) {
        self.wake_latency.clear();
        self.ipc.clear();
        self.controller.clear();
        self.sample_age.clear();
        self.start_ns = 0;
        self.end_ns = 0;
        self.ticks = 0;
        self.missed_ticks = 0;
        self.allocations = 0;
        self.send_allocations = 0;
    }

    /// The `/stats` record of this span; `dropped_records` is the loop's running count.
    pub fn summary(&self, dropped_records: u64) -> StatsRecord {
        StatsRecord {
            window_start_ns: self.start_ns,
            window_end_ns: self.end_ns,
            ticks: self.ticks,
            missed_ticks: self.missed_ticks,
            dropped_records,
            wake_latency: self.wake_latency.percentiles(),
            ipc: self.ipc.percentiles(),
            controller: self.controller.percentiles(),
            sample_age: self.sample_age.percentiles(),
            loop_allocations: self.allocations,
            send_allocations: self.send_allocations,
        }
    }
}

/// The exit report: one line per figure, in the format `bench/latency` parses:
/// `timing <name> count=<n> p50=<ns> p99=<ns> p99.9=<ns> max=<ns>`.
pub fn report_lines(stats: &StatsRecord) -> [String; 4] {
    let line = |name: &str, p: &Percentiles| {
        format!(
            "timing {name} count={} p50={} p99={} p99.9={} max={}",
            p.count, p.p50_ns, p.p99_ns, p.p999_ns, p.max_ns
        )
    };
    [
        line("wake_latency", &stats.wake_latency),
        line("ipc", &stats.ipc),
        line("controller", &stats.controller),
        line("sample_age", &stats.sample_age),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckets_tile_the_range_without_gaps_and_within_their_width() {
        // Every bucket's range starts one after the previous one's upper bound, and
        // a bucket spans at most 1/32 of its values.
        let mut lower = 0u64;
        for index in 0..BUCKETS {
            let upper = bucket_upper_bound(index);
            assert_eq!(bucket_of(lower), index, "lower end of bucket {index}");
            assert_eq!(bucket_of(upper), index, "upper end of bucket {index}");
            assert!(
                (upper - lower) as f64 <= lower.max(1) as f64 / 32.0 + 1.0,
                "bucket {index}: {lower}..={upper}"
            );
            lower = upper + 1;
        }
        assert_eq!(lower, 1 << 36);
        assert_eq!(bucket_of(u64::MAX), BUCKETS - 1);
    }

    #[test]
    fn quantiles_match_a_sorted_sample_within_a_bucket() {
        // The oracle: the exact order statistic of the same values, sorted.
        let mut values: Vec<u64> = (0..10_000u64)
            .map(|i| (i * 7_919 % 10_007) * 37 + (i % 13) * 1_000_003)
            .collect();
        let mut h = Histogram::default();
        values.iter().for_each(|&v| h.record(v));
        values.sort_unstable();
        for q in [0.0, 0.1, 0.5, 0.9, 0.99, 0.999, 1.0] {
            let rank = ((q * values.len() as f64).ceil() as usize).clamp(1, values.len());
            let exact = values[rank - 1];
            let got = h.quantile(q);
            assert!(got >= exact, "q {q}: {got} < exact {exact}");
            assert!(
                (got - exact) as f64 <= exact as f64 / 32.0 + 1.0,
                "q {q}: {got} vs exact {exact}"
            );
        }
        assert_eq!(h.percentiles().max_ns, *values.last().unwrap_or(&0));
        assert_eq!(h.quantile(1.0), h.percentiles().max_ns);
        assert_eq!(h.percentiles().count, 10_000);
    }

    #[test]
    fn small_values_are_exact_and_an_empty_histogram_reads_zero() {
        let mut h = Histogram::default();
        assert_eq!(h.percentiles(), Percentiles::default());
        for v in [3, 3, 3, 7] {
            h.record(v);
        }
        assert_eq!(h.quantile(0.5), 3);
        assert_eq!(h.quantile(0.99), 7);
        h.clear();
        assert_eq!(h.percentiles().count, 0);
        assert_eq!(h.quantile(0.5), 0);
    }

    #[test]
    fn windows_merge_into_the_whole_run() {
        let tick = |i: u64| TickTiming {
            wake_ns: 1_000 + i,
            wake_latency_ns: 50_000 + i * 10,
            ipc_ns: 2_000 + i,
            controller_ns: 40,
            sample_age_ns: (i > 0).then_some(100_000),
            missed_ticks: u32::from(i == 5),
            allocations: 0,
            send_allocations: 2,
        };
        let mut whole = TimingWindow::default();
        let mut window = TimingWindow::default();
        let mut direct = TimingWindow::default();
        for i in 0..10 {
            window.record(&tick(i));
            direct.record(&tick(i));
            if i % 4 == 3 {
                whole.merge(&window);
                window.clear();
            }
        }
        whole.merge(&window);
        assert_eq!(whole.summary(0), direct.summary(0));
        let s = whole.summary(7);
        assert_eq!((s.ticks, s.missed_ticks, s.dropped_records), (10, 1, 7));
        assert_eq!((s.loop_allocations, s.send_allocations), (0, 20));
        assert_eq!((s.window_start_ns, s.window_end_ns), (1_000, 1_009));
        assert_eq!(s.sample_age.count, 9);
        assert_eq!(s.wake_latency.max_ns, 50_090);
        let lines = report_lines(&s);
        assert!(lines[0].starts_with("timing wake_latency count=10 p50="));
        assert!(lines[2].ends_with("max=40"), "{}", lines[2]);
    }
}
