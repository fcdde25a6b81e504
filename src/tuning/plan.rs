//! Which studies a tuning command runs and where each writes: one per object type (`--object all`:
//! each of the nine) or one per part file, named `<what>-<hand>`; the one rule `grasptune tune` and
//! the Python `tune` follow.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::scenes::SceneSource;
use crate::error::{Error, Result};
use crate::sim::{Hand, ObjectKind, Part};

/// One study of a run.
#[derive(Clone, Debug)]
pub struct PlannedStudy {
    /// Its scenes.
    pub source: SceneSource,
    /// Its hand (`None`: the dataset's).
    pub hand: Option<Hand>,
    /// `<object>-<hand>`, `<part>-<hand>`, or `dataset`: the sub-folder of a run of several.
    pub name: String,
}

impl PlannedStudy {
    /// The study of a built-in type's or a dataset's scenes (`kind`: the type, when known), with
    /// `hand` or else the type's hand.
    pub fn of_source(source: SceneSource, kind: Option<ObjectKind>, hand: Option<Hand>) -> PlannedStudy {
        let hand = hand.or(kind.map(ObjectKind::hand));
        let name = match (kind, hand) {
            (Some(k), Some(h)) => format!("{k}-{h}"),
            _ => "dataset".to_string(),
        };
        PlannedStudy { source, hand, name }
    }

    /// Where the study writes under `root`: its own sub-folder when the run has several studies
    /// or no folder was given, else `root` itself.
    pub fn out(&self, root: &Path, several: bool, root_given: bool) -> PathBuf {
        if several || !root_given {
            root.join(&self.name)
        } else {
            root.to_path_buf()
        }
    }
}

/// One study per part file (all read first, so a bad file fails before any work): `scenes` piles
/// of `objects` (default: the part's `objects_per_pile`) from `seed`, each with `hand` or else
/// the part's own. Two parts of the same name are refused (their folders would clash).
pub fn part_studies(
    parts: &[PathBuf],
    hand: Option<Hand>,
    scenes: usize,
    objects: Option<usize>,
    seed: u64,
) -> Result<Vec<PlannedStudy>> {
    let mut studies: Vec<PlannedStudy> = Vec::new();
    for path in parts {
        let part = Arc::new(Part::load(path)?);
        let hand = hand.unwrap_or(part.hand);
        let name = format!("{}-{hand}", part.name);
        if studies.iter().any(|s| s.name == name) {
            return Err(Error::duplicate_part(part.name.clone()));
        }
        studies.push(PlannedStudy {
            source: SceneSource::Part { part, scenes, objects, seed },
            hand: Some(hand),
            name,
        });
    }
    Ok(studies)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn studies_are_named_by_what_and_hand_and_share_a_root_only_when_several() {
        let source = SceneSource::Synthetic { kind: ObjectKind::Hinge, scenes: 6, objects: None, seed: 0 };
        let s = PlannedStudy::of_source(source.clone(), Some(ObjectKind::Hinge), None);
        assert_eq!((s.name.as_str(), s.hand), ("hinge-suction", Some(Hand::Suction)));
        let s = PlannedStudy::of_source(source, Some(ObjectKind::Hinge), Some(Hand::TwoFinger));
        assert_eq!(s.name, "hinge-two-finger");
        let d = PlannedStudy::of_source(SceneSource::Dataset("d".into()), None, None);
        assert_eq!((d.name.as_str(), d.hand), ("dataset", None));
        let root = Path::new("r");
        assert_eq!(s.out(root, false, true), root);
        assert_eq!(s.out(root, true, true), root.join("hinge-two-finger"));
        assert_eq!(s.out(root, false, false), root.join("hinge-two-finger"));
    }

    #[test]
    fn part_studies_refuse_a_missing_file_and_a_repeated_name() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("parts");
        let one = root.join("ring.toml");
        let s = part_studies(std::slice::from_ref(&one), None, 6, None, 0).unwrap();
        assert_eq!(s.len(), 1);
        assert!(s[0].name.ends_with(&s[0].hand.unwrap().to_string()));
        let err = part_studies(&[one.clone(), one], None, 6, None, 0).unwrap_err().to_string();
        assert!(err.contains("both named"), "{err}");
        let err = part_studies(&[root.join("nope.toml")], None, 6, None, 0).unwrap_err().to_string();
        assert!(err.contains("nope.toml"), "{err}");
    }
}
