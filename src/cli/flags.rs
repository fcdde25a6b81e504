//! The one map from the library's field names to this CLI's flags: the library's errors name
//! fields (`workspace.roi`), the user typed flags (`--roi`), and the message must name what they
//! typed. Python has its own map (`python/src/conversion.rs`).

use grasptune::Error;

/// The flag that sets the library field `field`, where a command has one.
fn flag_of(field: &str) -> Option<&'static str> {
    Some(match field {
        "read.depth_scale" => "--depth-scale",
        "read.max_pixels" => "--max-pixels",
        "intrinsics.fx" => "--fx",
        "intrinsics.fy" => "--fy",
        "intrinsics.cx" => "--cx",
        "intrinsics.cy" => "--cy",
        "workspace.roi" => "--roi",
        "workspace.mask" => "--mask",
        "workspace.min_depth" => "--min-depth",
        "workspace.max_depth" => "--max-depth",
        "workspace.background" => "--background",
        "workspace.background_threshold" => "--background-threshold",
        "workspace.bin" => "--bin",
        "workspace.bin_margin" => "--bin-margin",
        "floor.threshold" => "--remove-floor",
        "floor.seed" => "--seed",
        "output" => "--output",
        "synth.object" => "--object",
        "synth.part" => "--part",
        "synth.scenes" => "--scenes",
        "synth.objects" => "--objects",
        "synth.out" => "--out",
        "scene_source.scenes" => "--scenes",
        "scene_source.objects" => "--objects",
        "tune.trials" => "--trials",
        "tune.jobs" => "--jobs",
        "tune.sampler" => "--sampler",
        "tune.test_fraction" => "--test-fraction",
        "tune.max_ms_per_frame" => "--max-ms-per-frame",
        "tune.clearing_piles" => "--clearing-piles",
        "tune.storage" => "--storage",
        "tune.study" => "--study",
        "tune.heartbeat_secs" => "--heartbeat-interval",
        "tune.grace_secs" => "--grace-period",
        "tune.retry_secs" => "--storage-retry",
        "tune.resume" => "--resume",
        "tune.out" => "--out",
        "tune.report_only" => "--report-only",
        "tune.part" => "--part",
        _ => return None,
    })
}

/// `e` naming flags instead of the library's fields (unknown names are kept: config keys such as
/// `suction.cup_radius` are what a config file holds).
pub(super) fn named_by_flags(e: Error) -> Error {
    e.rename_parameters(|field| flag_of(field).map(str::to_string))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn workspace_fields_become_flags() {
        let e = named_by_flags(Error::param("workspace.roi", "is empty"));
        assert_eq!(e.to_string(), "parameter `--roi`: is empty");
        let e = named_by_flags(Error::param("suction.cup_radius", "must be > 0"));
        assert_eq!(e.to_string(), "parameter `suction.cup_radius`: must be > 0");
    }

    #[test]
    fn tuning_fields_become_flags() {
        let e = named_by_flags(grasptune::tuning::check_trials(0).unwrap_err());
        assert_eq!(e.to_string(), "parameter `--trials`: must be in 1..=100000, got 0");
        let e = named_by_flags(Error::param("tune.grace_secs", "must exceed the heartbeat interval"));
        assert_eq!(e.to_string(), "parameter `--grace-period`: must exceed the heartbeat interval");
        let e = named_by_flags(Error::journal_exists("runs/a".into()));
        assert_eq!(
            e.to_string(),
            "runs/a holds a tuning journal: set `--resume` to continue that run, or choose another `--out`"
        );
        let e = named_by_flags(Error::resume_shared());
        assert_eq!(
            e.to_string(),
            "`--resume` continues a local journal; a `--storage` study is continued by starting a worker"
        );
        assert!(named_by_flags(Error::exported_elsewhere("s".into())).to_string().contains("`--report-only`"));
        assert!(named_by_flags(Error::duplicate_part("nut".into())).to_string().starts_with("two `--part` files"));
        assert!(named_by_flags(Error::storage_not_built()).to_string().starts_with("`--storage` needs"));
    }
}
