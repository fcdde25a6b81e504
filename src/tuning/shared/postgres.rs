//! A shared study in PostgreSQL, in Optuna's RDB schema (Optuna 5.x, alembic `v3.2.0.a`), so that
//! any number of `grasptune tune --storage ...` workers on any machines share it, and Optuna's own
//! tools (`optuna.load_study`, optuna-dashboard, Optuna workers) read and join it.
//!
//! Every step is one transaction, so a step that fails (the server went away) leaves the study
//! as it was, and is retried with backoff on a fresh connection for up to `retry_for` before the
//! worker stops with a message saying so. Claims and new trial numbers take the study row's lock
//! (`SELECT ... FOR UPDATE` on `studies`); a waiting trial is claimed with its row locked and its
//! state guarded (`state = 'WAITING'`). Each claimed trial gets a heartbeat row, refreshed by a
//! thread on its own connection; a claim first fails every running trial whose heartbeat is older
//! than the grace period and re-enqueues it with the same parameters (what Optuna's
//! `fail_stale_trials` with `RetryFailedTrialCallback` does: system attributes `fixed_params`,
//! `failed_trial`, `retry_history`).
//!
//! What grasptune keeps beside Optuna's columns: study system attributes `grasptune:header` (the
//! study's space, sampler, seed, direction, enqueued points: a joining worker must match it) and
//! `grasptune:run` (what the scores depend on: scenes, objective, split); trial system attributes
//! `grasptune:unit` (the sampler's exact unit-cube point), `grasptune:seconds` and
//! `grasptune:fail_reason`. Per-scene racing scores are the trial's intermediate values (step =
//! scene in evaluation order); a pruned trial's value is its mean over the scenes it ran, as
//! Optuna gives a pruned trial its last reported value.
//!
//! A study another tool created (`optuna.create_study`, one objective in our direction) is adopted
//! by the first grasptune worker: the attributes above are added, its trials become history.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use grasptune_tuner::{
    Claim, FinishedTrial, JournalHeader, Params, SearchSpace, SharedStorage, Snapshot, Trial, TrialOutcome, TunerError,
};
use postgres::error::SqlState;
use postgres::{Client, GenericClient, NoTls};
use serde_json::{json, Value};

use super::optuna::{distribution_json, external_value, internal_value, params_from_fixed, params_to_fixed};

/// The alembic revision of the schema this build reads and writes (Optuna 5.x).
pub(crate) const SCHEMA_VERSION: &str = "v3.2.0.a";

/// The schema, created in an empty database by the first worker.
const SCHEMA_SQL: &str = include_str!("optuna_schema.sql");

/// An arbitrary constant: the advisory lock under which a worker checks or creates the schema and
/// the study, so that workers started together do not both create them.
const SETUP_LOCK: i64 = 0x6772_6173_7074_756e;

/// Where and how to reach a shared study.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct PgSettings {
    /// `postgresql://USER[:PASSWORD]@HOST[:PORT]/DB` (`postgresql+psycopg://` as SQLAlchemy spells
    /// it is accepted too).
    pub url: String,
    /// The study's name.
    pub study: String,
    /// Seconds between heartbeats of a running trial.
    pub heartbeat: Duration,
    /// A running trial whose last heartbeat is older than this is failed and retried.
    pub grace: Duration,
    /// How long a step is retried while the server cannot be reached.
    pub retry_for: Duration,
}

/// A study in a PostgreSQL database, as one worker sees it.
pub(crate) struct PgStorage {
    settings: PgSettings,
    /// The URL without password, for messages.
    shown: String,
    space: SearchSpace,
    /// What the scores depend on (stored as `grasptune:run`, checked on joining).
    run: Value,
    client: Option<Client>,
    study_id: Option<i32>,
    beating: Arc<Mutex<BTreeSet<i32>>>,
    stop: Arc<AtomicBool>,
    heart: Option<JoinHandle<()>>,
}

/// A step's failure: the server's (retried when transient) or the study's (reported as is).
enum Fail {
    Pg(postgres::Error),
    Study(String),
}

impl From<postgres::Error> for Fail {
    fn from(e: postgres::Error) -> Self {
        Fail::Pg(e)
    }
}

type Step<T> = std::result::Result<T, Fail>;

fn storage_err(reason: String) -> TunerError {
    TunerError::Storage { reason }
}

/// Whether retrying the step on a fresh connection may succeed: the connection is gone, the
/// server is starting or stopping, or the transaction lost a race.
fn transient(e: &postgres::Error) -> bool {
    if e.is_closed() {
        return true;
    }
    match e.code() {
        None => e.as_db_error().is_none(),
        Some(c) => {
            let class = &c.code()[..2];
            class == "08"
                || class == "57"
                || *c == SqlState::T_R_SERIALIZATION_FAILURE
                || *c == SqlState::T_R_DEADLOCK_DETECTED
        }
    }
}

/// The URL with `postgresql://`, the driver suffix of SQLAlchemy URLs dropped; an error for
/// anything else.
pub(crate) fn normalise_url(url: &str) -> std::result::Result<String, String> {
    let (scheme, rest) = url.split_once("://").ok_or_else(|| format!("`{url}` is not a URL"))?;
    let base = scheme.split('+').next().unwrap_or("");
    if base != "postgresql" && base != "postgres" {
        return Err(format!("`{scheme}://` storage is not supported; use postgresql://USER@HOST:PORT/DB"));
    }
    let url = format!("postgresql://{rest}");
    url.parse::<postgres::Config>().map_err(|e| format!("`{}`: {e}", hide_password(&url)))?;
    Ok(url)
}

fn hide_password(url: &str) -> String {
    match (url.find("://"), url.rfind('@')) {
        (Some(s), Some(at)) if at > s => {
            let cred = &url[s + 3..at];
            match cred.split_once(':') {
                Some((user, _)) => format!("{}{user}:***{}", &url[..s + 3], &url[at..]),
                None => url.to_string(),
            }
        }
        _ => url.to_string(),
    }
}

impl PgStorage {
    /// A worker's handle on study `settings.study` over `space`; `run` describes what the scores
    /// depend on. Connects lazily (the first step connects, with the same retries as any).
    pub(crate) fn new(settings: PgSettings, space: SearchSpace, run: Value) -> grasptune_tuner::Result<Self> {
        let url = normalise_url(&settings.url).map_err(storage_err)?;
        let shown = hide_password(&url);
        if settings.study.is_empty() || settings.study.len() > 512 {
            return Err(storage_err("the study's name must have 1 to 512 characters".into()));
        }
        Ok(PgStorage {
            settings: PgSettings { url, ..settings },
            shown,
            space,
            run,
            client: None,
            study_id: None,
            beating: Arc::default(),
            stop: Arc::default(),
            heart: None,
        })
    }

    /// Runs `step` in a transaction, retrying transient failures with backoff on fresh connections
    /// for up to `retry_for`.
    fn step<T>(
        &mut self,
        what: &str,
        mut step: impl FnMut(&mut postgres::Transaction<'_>) -> Step<T>,
    ) -> grasptune_tuner::Result<T> {
        let deadline = Instant::now() + self.settings.retry_for;
        let mut delay = Duration::from_millis(200);
        loop {
            let attempt: Step<T> = (|| {
                if self.client.as_ref().is_none_or(|c| c.is_closed()) {
                    self.client = None;
                    self.client = Some(Client::connect(&self.settings.url, NoTls)?);
                }
                let client = self.client.as_mut().expect("connected above");
                let mut tx = client.transaction()?;
                let out = step(&mut tx)?;
                tx.commit()?;
                Ok(out)
            })();
            match attempt {
                Ok(v) => return Ok(v),
                Err(Fail::Study(reason)) => return Err(storage_err(reason)),
                Err(Fail::Pg(e)) if transient(&e) && Instant::now() < deadline => {
                    if self.client.as_ref().is_some_and(|c| c.is_closed()) {
                        self.client = None;
                    }
                    std::thread::sleep(delay.min(deadline.saturating_duration_since(Instant::now())));
                    delay = (delay * 2).min(Duration::from_secs(5));
                }
                Err(Fail::Pg(e)) if transient(&e) => {
                    return Err(storage_err(format!(
                        "PostgreSQL at {} could not {what} for {:.0} s (last error: {}); the study is unchanged by that step, and workers can continue it once the server is back",
                        self.shown,
                        self.settings.retry_for.as_secs_f64(),
                        error_text(&e)
                    )))
                }
                Err(Fail::Pg(e)) => {
                    return Err(storage_err(format!("PostgreSQL at {}: {what}: {}", self.shown, error_text(&e))))
                }
            }
        }
    }

    fn study_id(&self) -> i32 {
        self.study_id.expect("open() sets the study id before any other step")
    }

    /// Starts the heartbeat thread (once), on its own connection.
    fn start_heart(&mut self) {
        if self.heart.is_some() {
            return;
        }
        let (url, every) = (self.settings.url.clone(), self.settings.heartbeat);
        let (beating, stop) = (self.beating.clone(), self.stop.clone());
        self.heart = Some(std::thread::spawn(move || {
            let mut client: Option<Client> = None;
            let tick = Duration::from_millis(50).min(every);
            let mut last = Instant::now();
            while !stop.load(Ordering::Relaxed) {
                std::thread::sleep(tick);
                if last.elapsed() < every {
                    continue;
                }
                last = Instant::now();
                let ids: Vec<i32> = beating.lock().expect("heartbeat set").iter().copied().collect();
                if ids.is_empty() {
                    continue;
                }
                if client.as_ref().is_none_or(|c| c.is_closed()) {
                    client = Client::connect(&url, NoTls).ok();
                }
                // A missed beat is retried on the next tick; the claims report a lost server.
                if let Some(c) = client.as_mut() {
                    for id in ids {
                        if beat(c, id).is_err() {
                            break;
                        }
                    }
                }
            }
        }));
    }
}

impl Drop for PgStorage {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.heart.take() {
            let _ = h.join();
        }
    }
}

fn error_text(e: &postgres::Error) -> String {
    match e.as_db_error() {
        Some(db) => db.message().to_string(),
        None => {
            let mut s = e.to_string();
            let mut src = std::error::Error::source(e);
            while let Some(inner) = src {
                s = format!("{s}: {inner}");
                src = inner.source();
            }
            s
        }
    }
}

/// Records a heartbeat of trial `id`, as Optuna does (the server's clock, the session's local time).
fn beat(c: &mut impl GenericClient, id: i32) -> Result<u64, postgres::Error> {
    c.execute(
        "INSERT INTO trial_heartbeats (trial_id, heartbeat) VALUES ($1, LOCALTIMESTAMP)
         ON CONFLICT (trial_id) DO UPDATE SET heartbeat = EXCLUDED.heartbeat",
        &[&id],
    )
}

/// Checks the schema's version, or creates the schema in a database without one.
fn ensure_schema(tx: &mut postgres::Transaction<'_>, shown: &str) -> Step<()> {
    let has = |tx: &mut postgres::Transaction<'_>, table: &str| -> Step<bool> {
        let row = tx.query_one("SELECT to_regclass($1) IS NOT NULL", &[&table])?;
        Ok(row.get(0))
    };
    if has(tx, "alembic_version")? {
        let versions: Vec<String> =
            tx.query("SELECT version_num FROM alembic_version", &[])?.iter().map(|r| r.get(0)).collect();
        if versions != [SCHEMA_VERSION] {
            return Err(Fail::Study(format!(
                "the database at {shown} holds Optuna schema version {} but this grasptune speaks {SCHEMA_VERSION} (Optuna 5.x): upgrade it with `optuna storage upgrade --storage URL`, or use another database",
                if versions.is_empty() { "(none)".to_string() } else { versions.join(", ") }
            )));
        }
        return Ok(());
    }
    if has(tx, "studies")? || has(tx, "trials")? {
        return Err(Fail::Study(format!(
            "the database at {shown} has `studies` or `trials` tables but no `alembic_version`: it is not an Optuna storage grasptune can use"
        )));
    }
    tx.batch_execute(SCHEMA_SQL)?;
    Ok(())
}

fn set_trial_attr(tx: &mut impl GenericClient, table: &str, trial_id: i32, key: &str, value: &Value) -> Step<()> {
    let sql = format!(
        "INSERT INTO {table} (trial_id, key, value_json) VALUES ($1, $2, $3)
         ON CONFLICT (trial_id, key) DO UPDATE SET value_json = EXCLUDED.value_json"
    );
    tx.execute(&sql, &[&trial_id, &key, &value.to_string()])?;
    Ok(())
}

/// Inserts a trial numbered after every trial of the study (the caller holds the study lock).
fn insert_trial(tx: &mut impl GenericClient, study_id: i32, state: &str) -> Step<(i32, i32)> {
    let number: i64 = tx.query_one("SELECT count(*) FROM trials WHERE study_id = $1", &[&study_id])?.get(0);
    let number = i32::try_from(number).map_err(|_| Fail::Study("too many trials".into()))?;
    // `state` is one of our constants; Optuna's enum type takes a text literal.
    let start = if state == "RUNNING" { "(now() AT TIME ZONE 'UTC')" } else { "NULL" };
    let sql = format!(
        "INSERT INTO trials (number, study_id, state, datetime_start) VALUES ($1, $2, '{state}', {start}) RETURNING trial_id"
    );
    let id: i32 = tx.query_one(&sql, &[&number, &study_id])?.get(0);
    Ok((id, number))
}

fn direction_name(d: grasptune_tuner::Direction) -> &'static str {
    match d {
        grasptune_tuner::Direction::Minimize => "MINIMIZE",
        grasptune_tuner::Direction::Maximize => "MAXIMIZE",
    }
}

/// Makes study `id` (just created, or made by another tool) a grasptune study: checks its
/// direction, records the header and the run, and enqueues the first trials as waiting ones.
fn adopt(
    tx: &mut postgres::Transaction<'_>,
    id: i32,
    study: &str,
    header: &JournalHeader,
    header_json: &Value,
    run: &Value,
    enqueued: &[Trial],
) -> Step<()> {
    let directions: Vec<String> = tx
        .query("SELECT direction::text FROM study_directions WHERE study_id = $1 ORDER BY objective", &[&id])?
        .iter()
        .map(|r| r.get(0))
        .collect();
    let mine = direction_name(header.direction);
    if directions != [mine] && directions != ["NOT_SET"] {
        return Err(Fail::Study(format!(
            "study `{study}` has directions {directions:?}; grasptune tunes one objective, {mine}: choose another study name"
        )));
    }
    if directions == ["NOT_SET"] {
        tx.execute(&format!("UPDATE study_directions SET direction = '{mine}' WHERE study_id = $1"), &[&id])?;
    }
    for (key, value) in [("grasptune:header", header_json), ("grasptune:run", run)] {
        tx.execute(
            "INSERT INTO study_system_attributes (study_id, key, value_json) VALUES ($1, $2, $3)",
            &[&id, &key, &value.to_string()],
        )?;
    }
    for t in enqueued {
        let (trial_id, _) = insert_trial(tx, id, "WAITING")?;
        set_trial_attr(tx, "trial_system_attributes", trial_id, "fixed_params", &params_to_fixed(&t.params))?;
        set_trial_attr(tx, "trial_system_attributes", trial_id, "grasptune:unit", &json!(t.unit))?;
    }
    Ok(())
}

/// A trial row with what grasptune reads of it.
struct Row {
    trial_id: i32,
    number: i32,
    state: String,
    params: BTreeMap<String, (f64, String)>,
    value: Option<f64>,
    steps: Vec<(i32, f64)>,
    seconds: f64,
    attrs: HashMap<String, Value>,
    metrics: BTreeMap<String, f64>,
}

/// Every trial of the study, by number.
fn load_rows(tx: &mut impl GenericClient, study_id: i32) -> Step<Vec<Row>> {
    let mut rows: Vec<Row> = tx
        .query(
            "SELECT trial_id, number, state::text,
                    COALESCE(EXTRACT(EPOCH FROM (datetime_complete - datetime_start))::float8, 0)
             FROM trials WHERE study_id = $1 ORDER BY number, trial_id",
            &[&study_id],
        )?
        .iter()
        .map(|r| Row {
            trial_id: r.get(0),
            number: r.get::<_, Option<i32>>(1).unwrap_or(-1),
            state: r.get(2),
            params: BTreeMap::new(),
            value: None,
            steps: Vec::new(),
            seconds: r.get(3),
            attrs: HashMap::new(),
            metrics: BTreeMap::new(),
        })
        .collect();
    let index: HashMap<i32, usize> = rows.iter().enumerate().map(|(i, r)| (r.trial_id, i)).collect();
    let of_study = "trial_id IN (SELECT trial_id FROM trials WHERE study_id = $1)";
    for r in tx.query(
        &format!("SELECT trial_id, param_name, param_value, distribution_json FROM trial_params WHERE {of_study}"),
        &[&study_id],
    )? {
        if let (Some(&i), Some(name), Some(v), Some(d)) = (
            index.get(&r.get::<_, i32>(0)),
            r.get::<_, Option<String>>(1),
            r.get::<_, Option<f64>>(2),
            r.get::<_, Option<String>>(3),
        ) {
            rows[i].params.insert(name, (v, d));
        }
    }
    for r in tx.query(
        &format!(
            "SELECT trial_id, CASE value_type::text WHEN 'FINITE' THEN value WHEN 'INF_POS' THEN 'Infinity'::float8
                    ELSE '-Infinity'::float8 END
             FROM trial_values WHERE objective = 0 AND {of_study}"
        ),
        &[&study_id],
    )? {
        if let Some(&i) = index.get(&r.get::<_, i32>(0)) {
            rows[i].value = r.get(1);
        }
    }
    for r in tx.query(
        &format!(
            "SELECT trial_id, step, CASE intermediate_value_type::text WHEN 'FINITE' THEN intermediate_value
                    WHEN 'INF_POS' THEN 'Infinity'::float8 WHEN 'INF_NEG' THEN '-Infinity'::float8 ELSE 'NaN'::float8 END
             FROM trial_intermediate_values WHERE {of_study} ORDER BY trial_id, step"
        ),
        &[&study_id],
    )? {
        if let Some(&i) = index.get(&r.get::<_, i32>(0)) {
            rows[i].steps.push((r.get(1), r.get(2)));
        }
    }
    for r in tx.query(
        &format!(
            "SELECT trial_id, key, value_json FROM trial_system_attributes WHERE {of_study}
               AND key IN ('grasptune:unit', 'grasptune:seconds', 'grasptune:fail_reason', 'failed_trial', 'fixed_params', 'retry_history')"
        ),
        &[&study_id],
    )? {
        let (Some(&i), Some(k), Some(v)) =
            (index.get(&r.get::<_, i32>(0)), r.get::<_, Option<String>>(1), r.get::<_, Option<String>>(2))
        else {
            continue;
        };
        if let Ok(v) = serde_json::from_str(&v) {
            rows[i].attrs.insert(k, v);
        }
    }
    for r in tx
        .query(&format!("SELECT trial_id, key, value_json FROM trial_user_attributes WHERE {of_study}"), &[&study_id])?
    {
        let (Some(&i), Some(k), Some(v)) =
            (index.get(&r.get::<_, i32>(0)), r.get::<_, Option<String>>(1), r.get::<_, Option<String>>(2))
        else {
            continue;
        };
        if let Some(x) = serde_json::from_str::<Value>(&v).ok().and_then(|v| v.as_f64()) {
            rows[i].metrics.insert(k, x);
        }
    }
    Ok(rows)
}

impl Row {
    /// The trial's parameters over `space` (every parameter of the space must have a row).
    fn params(&self, space: &SearchSpace) -> std::result::Result<Params, String> {
        let mut p = Params::new();
        for spec in space.params() {
            let value = match (self.params.get(&spec.name), &spec.domain) {
                (Some((v, d)), _) => external_value(&spec.name, d, *v).map_err(|e| e.to_string())?,
                // Another tool's trial need not set what the space fixes.
                (None, grasptune_tuner::Domain::Fixed { value }) => value.clone(),
                (None, _) => return Err(format!("no value for parameter `{}`", spec.name)),
            };
            p.insert(&spec.name, value);
        }
        space.restrict(&p).map_err(|e| e.to_string())
    }

    /// The sampler's point: the recorded one, or (a trial another tool made) the parameters' point.
    fn unit(&self, space: &SearchSpace, params: &Params) -> std::result::Result<Vec<f64>, String> {
        match self.attrs.get("grasptune:unit").and_then(|v| serde_json::from_value::<Vec<f64>>(v.clone()).ok()) {
            Some(u) if u.len() == space.dim() => Ok(u),
            _ => space.to_unit(params).map_err(|e| e.to_string()),
        }
    }

    fn trial(&self, space: &SearchSpace) -> std::result::Result<Trial, String> {
        let params = self.params(space)?;
        let unit = self.unit(space, &params)?;
        Ok(Trial { id: self.number as u64, params, unit })
    }

    /// The per-scene scores: the intermediate values when they are steps 0, 1, 2, ...
    fn scene_scores(&self) -> Vec<f64> {
        let contiguous = self.steps.iter().enumerate().all(|(i, (s, _))| *s == i as i32);
        if contiguous {
            self.steps.iter().map(|(_, v)| *v).collect()
        } else {
            Vec::new()
        }
    }

    fn outcome(&self) -> Option<TrialOutcome> {
        let seconds = self.attrs.get("grasptune:seconds").and_then(Value::as_f64).unwrap_or(self.seconds);
        let scores = self.scene_scores();
        let n = scores.len() as u64;
        let metrics = self.metrics.clone();
        match self.state.as_str() {
            "COMPLETE" => Some(TrialOutcome::Complete {
                value: self.value.unwrap_or(f64::NAN),
                metrics,
                scenes_evaluated: n,
                seconds,
                scene_scores: scores,
            }),
            "PRUNED" => Some(TrialOutcome::Pruned {
                value_so_far: self.value.unwrap_or_else(|| {
                    if n > 0 {
                        scores.iter().sum::<f64>() / n as f64
                    } else {
                        f64::NAN
                    }
                }),
                metrics,
                scenes_evaluated: n,
                seconds,
                scene_scores: scores,
            }),
            "FAIL" => Some(TrialOutcome::Failed {
                reason: self
                    .attrs
                    .get("grasptune:fail_reason")
                    .and_then(Value::as_str)
                    .unwrap_or("failed (state FAIL in the storage)")
                    .to_string(),
                seconds,
            }),
            _ => None,
        }
    }
}

/// Numbers of the failed trials that a later trial retries.
fn retried(rows: &[Row]) -> BTreeSet<i64> {
    rows.iter().filter_map(|r| r.attrs.get("failed_trial").and_then(Value::as_i64)).collect()
}

/// The finished trials that count (a retried failure does not) and the running ones.
fn snapshot(rows: &[Row], space: &SearchSpace, study: &str) -> Step<Snapshot> {
    let retried = retried(rows);
    let mut snap = Snapshot::default();
    for r in rows {
        if r.state == "RUNNING" {
            // Another tool's running trial may not have all its parameters yet: not in flight.
            if let Ok(t) = r.trial(space) {
                snap.running.push(t);
            }
            continue;
        }
        let Some(outcome) = r.outcome() else { continue };
        if r.state == "FAIL" && retried.contains(&(r.number as i64)) {
            continue;
        }
        let t = r.trial(space).map_err(|e| Fail::Study(format!("study `{study}`, trial {}: {e}", r.number)))?;
        let value_ok = outcome.value().is_none_or(f64::is_finite);
        let outcome = if value_ok {
            outcome
        } else {
            TrialOutcome::Failed { reason: "no finite value in the storage".into(), seconds: outcome.seconds() }
        };
        snap.finished.push(FinishedTrial { id: t.id, params: t.params, unit: t.unit, outcome });
    }
    Ok(snap)
}

/// Trials that count against the budget: all but the failures a retry replaces.
fn counted(rows: &[Row]) -> u64 {
    let retried = retried(rows);
    rows.iter().filter(|r| !(r.state == "FAIL" && retried.contains(&(r.number as i64)))).count() as u64
}

/// Writes the parameters, point and heartbeat of a trial that starts running now.
fn start_trial(tx: &mut impl GenericClient, space: &SearchSpace, trial_id: i32, t: &Trial) -> Step<()> {
    for spec in space.params() {
        let v = t.params.get(&spec.name).ok_or_else(|| Fail::Study(format!("trial {}: no `{}`", t.id, spec.name)))?;
        let internal = internal_value(spec, v).map_err(|e| Fail::Study(e.to_string()))?;
        tx.execute(
            "INSERT INTO trial_params (trial_id, param_name, param_value, distribution_json) VALUES ($1, $2, $3, $4)
             ON CONFLICT (trial_id, param_name) DO UPDATE SET param_value = EXCLUDED.param_value,
                 distribution_json = EXCLUDED.distribution_json",
            &[&trial_id, &spec.name, &internal, &distribution_json(spec).to_string()],
        )?;
    }
    set_trial_attr(tx, "trial_system_attributes", trial_id, "grasptune:unit", &json!(t.unit))?;
    beat(tx, trial_id)?;
    Ok(())
}

impl SharedStorage for PgStorage {
    fn describe(&self) -> String {
        format!("{} at {}", self.settings.study, self.shown)
    }

    fn open(
        &mut self,
        header: &JournalHeader,
        enqueued: &[Trial],
        create: bool,
    ) -> grasptune_tuner::Result<Option<JournalHeader>> {
        let (shown, study) = (self.shown.clone(), self.settings.study.clone());
        let header_json = serde_json::to_value(header).map_err(|e| storage_err(e.to_string()))?;
        let run = self.run.clone();
        let (id, theirs) = self.step("open the study", |tx| {
            tx.execute("SELECT pg_advisory_xact_lock($1)", &[&SETUP_LOCK])?;
            ensure_schema(tx, &shown)?;
            let found = tx.query_opt("SELECT study_id FROM studies WHERE study_name = $1", &[&study])?;
            if let Some(row) = found {
                let id: i32 = row.get(0);
                let attr = |tx: &mut postgres::Transaction<'_>, key: &str| -> Step<Option<Value>> {
                    let v: Option<Option<String>> = tx
                        .query_opt("SELECT value_json FROM study_system_attributes WHERE study_id = $1 AND key = $2", &[&id, &key])?
                        .map(|r| r.get(0));
                    Ok(v.flatten().and_then(|s| serde_json::from_str(&s).ok()))
                };
                let Some(h) = attr(tx, "grasptune:header")? else {
                    // A study another tool made (`optuna.create_study`): adopted when its direction
                    // is ours; its trials are history if they set this space's parameters.
                    adopt(tx, id, &study, header, &header_json, &run, enqueued)?;
                    return Ok((id, None));
                };
                let h: JournalHeader = serde_json::from_value(h)
                    .map_err(|e| Fail::Study(format!("study `{study}`: unreadable grasptune:header ({e})")))?;
                if let Some(theirs) = attr(tx, "grasptune:run")? {
                    if theirs != run {
                        return Err(Fail::Study(format!(
                            "study `{study}` was created for another run ({theirs}; this worker: {run}); join it with the same arguments or choose another study name"
                        )));
                    }
                }
                return Ok((id, Some(h)));
            }
            if !create {
                return Err(Fail::Study(format!("no study `{study}` at {shown}")));
            }
            let id: i32 = tx.query_one("INSERT INTO studies (study_name) VALUES ($1) RETURNING study_id", &[&study])?.get(0);
            tx.execute(
                &format!(
                    "INSERT INTO study_directions (direction, study_id, objective) VALUES ('{}', $1, 0)",
                    direction_name(header.direction)
                ),
                &[&id],
            )?;
            adopt(tx, id, &study, header, &header_json, &run, enqueued)?;
            Ok((id, None))
        })?;
        self.study_id = Some(id);
        Ok(theirs)
    }

    fn claim(
        &mut self,
        id_limit: u64,
        propose: &mut dyn FnMut(u64, &Snapshot) -> grasptune_tuner::Result<Trial>,
    ) -> grasptune_tuner::Result<Claim> {
        let study_id = self.study_id();
        let space = self.space.clone();
        let study = self.settings.study.clone();
        let grace = self.settings.grace.as_secs_f64();
        let (claim, trial_id) = self.step("claim a trial", |tx| {
            tx.execute("SELECT study_id FROM studies WHERE study_id = $1 FOR UPDATE", &[&study_id])?;
            // Stale trials: failed, and re-enqueued with the same parameters.
            let stale = tx.query(
                "SELECT t.trial_id FROM trials t JOIN trial_heartbeats h ON h.trial_id = t.trial_id
                 WHERE t.study_id = $1 AND t.state = 'RUNNING' AND h.heartbeat < LOCALTIMESTAMP - make_interval(secs => $2)
                 ORDER BY t.number FOR UPDATE OF t",
                &[&study_id, &grace],
            )?;
            if !stale.is_empty() {
                let rows = load_rows(tx, study_id)?;
                for s in stale {
                    let tid: i32 = s.get(0);
                    let Some(r) = rows.iter().find(|r| r.trial_id == tid) else { continue };
                    tx.execute(
                        "UPDATE trials SET state = 'FAIL', datetime_complete = (now() AT TIME ZONE 'UTC') WHERE trial_id = $1 AND state = 'RUNNING'",
                        &[&tid],
                    )?;
                    let reason = format!("heartbeat older than {grace} s: the worker died or lost the server");
                    set_trial_attr(tx, "trial_system_attributes", tid, "grasptune:fail_reason", &json!(reason))?;
                    let Ok(t) = r.trial(&space) else { continue };
                    let (new_id, _) = insert_trial(tx, study_id, "WAITING")?;
                    let mut history: Vec<Value> =
                        r.attrs.get("retry_history").and_then(Value::as_array).cloned().unwrap_or_default();
                    history.push(json!(r.number));
                    set_trial_attr(tx, "trial_system_attributes", new_id, "fixed_params", &params_to_fixed(&t.params))?;
                    set_trial_attr(tx, "trial_system_attributes", new_id, "failed_trial", &json!(r.number))?;
                    set_trial_attr(tx, "trial_system_attributes", new_id, "retry_history", &Value::Array(history))?;
                    set_trial_attr(tx, "trial_system_attributes", new_id, "grasptune:unit", &json!(t.unit))?;
                }
            }
            // A waiting trial (enqueued, or a retry) first.
            let waiting = tx.query_opt(
                "SELECT trial_id, number FROM trials WHERE study_id = $1 AND state = 'WAITING'
                 ORDER BY number LIMIT 1 FOR UPDATE SKIP LOCKED",
                &[&study_id],
            )?;
            if let Some(w) = waiting {
                let (tid, number): (i32, i32) = (w.get(0), w.get(1));
                let n = tx.execute(
                    "UPDATE trials SET state = 'RUNNING', datetime_start = (now() AT TIME ZONE 'UTC')
                     WHERE trial_id = $1 AND state = 'WAITING'",
                    &[&tid],
                )?;
                if n == 1 {
                    let attrs: HashMap<String, Value> = tx
                        .query(
                            "SELECT key, value_json FROM trial_system_attributes WHERE trial_id = $1 AND key IN ('fixed_params', 'grasptune:unit')",
                            &[&tid],
                        )?
                        .iter()
                        .filter_map(|r| {
                            let v: Option<String> = r.get(1);
                            Some((r.get::<_, String>(0), serde_json::from_str(&v?).ok()?))
                        })
                        .collect();
                    let fixed = attrs.get("fixed_params").cloned().unwrap_or(json!({}));
                    let params = match params_from_fixed(&space, &fixed) {
                        Ok(p) => p,
                        Err(e) => {
                            // Not runnable here: failed with the reason, not retried.
                            tx.execute(
                                "UPDATE trials SET state = 'FAIL', datetime_complete = (now() AT TIME ZONE 'UTC') WHERE trial_id = $1",
                                &[&tid],
                            )?;
                            set_trial_attr(tx, "trial_system_attributes", tid, "grasptune:fail_reason", &json!(e.to_string()))?;
                            return Ok((Claim::Wait, None));
                        }
                    };
                    let unit = match attrs.get("grasptune:unit").and_then(|v| serde_json::from_value::<Vec<f64>>(v.clone()).ok()) {
                        Some(u) if u.len() == space.dim() => u,
                        _ => space.to_unit(&params).map_err(|e| Fail::Study(e.to_string()))?,
                    };
                    let t = Trial { id: number as u64, params, unit };
                    start_trial(tx, &space, tid, &t)?;
                    return Ok((Claim::Trial(t), Some(tid)));
                }
            }
            let rows = load_rows(tx, study_id)?;
            if counted(&rows) < id_limit {
                let snap = snapshot(&rows, &space, &study)?;
                let (tid, number) = insert_trial(tx, study_id, "RUNNING")?;
                let mut t = propose(number as u64, &snap).map_err(|e| Fail::Study(e.to_string()))?;
                t.id = number as u64;
                start_trial(tx, &space, tid, &t)?;
                return Ok((Claim::Trial(t), Some(tid)));
            }
            let running = rows.iter().any(|r| r.state == "RUNNING" || r.state == "WAITING");
            Ok((if running { Claim::Wait } else { Claim::Done }, None))
        })?;
        if let Some(tid) = trial_id {
            self.beating.lock().expect("heartbeat set").insert(tid);
            self.start_heart();
        }
        Ok(claim)
    }

    fn finish(&mut self, trial: &Trial, outcome: &TrialOutcome) -> grasptune_tuner::Result<bool> {
        let study_id = self.study_id();
        let number =
            i32::try_from(trial.id).map_err(|_| storage_err(format!("trial number {} too large", trial.id)))?;
        let state = match outcome {
            TrialOutcome::Complete { .. } => "COMPLETE",
            TrialOutcome::Pruned { .. } => "PRUNED",
            TrialOutcome::Failed { .. } => "FAIL",
        };
        let done = self.step("store a trial's result", |tx| {
            let Some(row) = tx.query_opt(
                "SELECT trial_id FROM trials WHERE study_id = $1 AND number = $2 AND state = 'RUNNING' FOR UPDATE",
                &[&study_id, &number],
            )?
            else {
                return Ok(None);
            };
            let tid: i32 = row.get(0);
            tx.execute("DELETE FROM trial_intermediate_values WHERE trial_id = $1", &[&tid])?;
            for (step, v) in outcome.scene_scores().iter().enumerate() {
                let (value, kind) = if v.is_nan() {
                    (None, "NAN")
                } else if *v == f64::INFINITY {
                    (None, "INF_POS")
                } else if *v == f64::NEG_INFINITY {
                    (None, "INF_NEG")
                } else {
                    (Some(*v), "FINITE")
                };
                tx.execute(
                    &format!(
                        "INSERT INTO trial_intermediate_values (trial_id, step, intermediate_value, intermediate_value_type)
                         VALUES ($1, $2, $3, '{kind}')"
                    ),
                    &[&tid, &(step as i32), &value],
                )?;
            }
            if let Some(v) = outcome.value() {
                tx.execute(
                    "INSERT INTO trial_values (trial_id, objective, value, value_type) VALUES ($1, 0, $2, 'FINITE')
                     ON CONFLICT (trial_id, objective) DO UPDATE SET value = EXCLUDED.value, value_type = EXCLUDED.value_type",
                    &[&tid, &v],
                )?;
            }
            if let Some(m) = outcome.metrics() {
                for (k, v) in m {
                    set_trial_attr(tx, "trial_user_attributes", tid, k, &json!(v))?;
                }
            }
            set_trial_attr(tx, "trial_system_attributes", tid, "grasptune:seconds", &json!(outcome.seconds()))?;
            if let TrialOutcome::Failed { reason, .. } = outcome {
                set_trial_attr(tx, "trial_system_attributes", tid, "grasptune:fail_reason", &json!(reason))?;
            }
            tx.execute(
                &format!("UPDATE trials SET state = '{state}', datetime_complete = (now() AT TIME ZONE 'UTC') WHERE trial_id = $1"),
                &[&tid],
            )?;
            Ok(Some(tid))
        })?;
        let mut beating = self.beating.lock().expect("heartbeat set");
        match done {
            Some(tid) => {
                beating.remove(&tid);
                Ok(true)
            }
            None => {
                // Failed as stale meanwhile: stop beating for whatever row it was.
                let tids: Vec<i32> = beating.iter().copied().collect();
                drop(beating);
                let stale: Vec<i32> = self.step("check a trial's state", |tx| {
                    let mut gone = Vec::new();
                    for tid in &tids {
                        let s: Option<String> = tx
                            .query_opt("SELECT state::text FROM trials WHERE trial_id = $1", &[tid])?
                            .map(|r| r.get(0));
                        if s.as_deref() != Some("RUNNING") {
                            gone.push(*tid);
                        }
                    }
                    Ok(gone)
                })?;
                let mut beating = self.beating.lock().expect("heartbeat set");
                for tid in stale {
                    beating.remove(&tid);
                }
                Ok(false)
            }
        }
    }

    fn finished(&mut self) -> grasptune_tuner::Result<Vec<FinishedTrial>> {
        let study_id = self.study_id();
        let space = self.space.clone();
        let study = self.settings.study.clone();
        self.step("read the trials", |tx| {
            let rows = load_rows(tx, study_id)?;
            Ok(snapshot(&rows, &space, &study)?.finished)
        })
    }

    fn claim_export(&mut self, budget: u64) -> grasptune_tuner::Result<bool> {
        let study_id = self.study_id();
        let key = format!("grasptune:export:{budget}");
        let host = std::env::var("HOSTNAME").unwrap_or_default();
        let who = json!({"pid": std::process::id(), "host": host});
        self.step("claim the export", |tx| {
            let n = tx.execute(
                "INSERT INTO study_system_attributes (study_id, key, value_json) VALUES ($1, $2, $3)
                 ON CONFLICT (study_id, key) DO NOTHING",
                &[&study_id, &key, &who.to_string()],
            )?;
            Ok(n == 1)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_are_checked_and_passwords_hidden() {
        assert_eq!(normalise_url("postgresql+psycopg://u@h:5/db").unwrap(), "postgresql://u@h:5/db");
        assert_eq!(normalise_url("postgres://u@h/db").unwrap(), "postgresql://u@h/db");
        assert!(normalise_url("sqlite:///x.db").unwrap_err().contains("not supported"));
        assert!(normalise_url("localhost:5432").unwrap_err().contains("not a URL"));
        assert_eq!(hide_password("postgresql://u:secret@h/db"), "postgresql://u:***@h/db");
        assert_eq!(hide_password("postgresql://u@h/db"), "postgresql://u@h/db");
    }
}
