//! The library's error type, and the errors of each area it wraps.
//!
//! [`Error`] is what every fallible function returns. The errors of one area are enums of their
//! own, which [`Error`] wraps (`#[from]`) and displays unchanged (`#[error(transparent)]`):
//! - [`TableError`]: demonstration tables (CSV, Parquet, marker tracks), with polars' error as the
//!   source;
//! - [`McapError`]: MCAP recordings and their JSON or CDR messages;
//! - [`RobotError`]: the robot model, with urdf-rs's error as the source, and joint values;
//! - [`SettingsError`]: a setting out of range, or a TOML file, with the parser's error as the
//!   source;
//! - [`RerunError`]: the Rerun SDK's error while a recording is built.
//!
//! A test matches an area's variant through its wrapper:
//! `Err(Error::Settings(SettingsError::Invalid { field: "trials", .. }))`.
//!
//! Every variant carries the data a user needs to find and fix the problem: the file, the row
//! (1-based, counting data rows, the header excluded), the column, the offending value.
//! Numerical solvers do not use this type for "did not converge": they return a status in their
//! result instead (see [`crate::stats::MeanStatus`]); `Err` is for malformed input.

use std::path::PathBuf;

/// Result alias used throughout the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in the library.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be opened, read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },

    /// A pose cannot be represented in a coordinate system (on its axis, at its origin, at the
    /// spherical frame's antipode).
    #[error("pose cannot be represented in `{system}`: {reason}")]
    Unrepresentable {
        /// The coordinate system.
        system: &'static str,
        /// Why (with the offending quantity).
        reason: String,
    },

    /// A coordinate-system name that geomimic does not know.
    #[error("unknown coordinate system `{name}` (known: {known})")]
    UnknownSystem {
        /// The name given.
        name: String,
        /// The names geomimic knows.
        known: String,
    },

    /// A coordinate system used with poses of the wrong dimension.
    #[error("coordinate system `{system}` does not apply to {dimension}-D poses")]
    WrongDimension {
        /// The coordinate system.
        system: &'static str,
        /// The poses' dimension (2 or 3).
        dimension: usize,
    },

    /// Every candidate coordinate system was excluded.
    #[error("no candidate coordinate system can represent the poses: {reasons}")]
    NoCandidate {
        /// Why each candidate was excluded.
        reasons: String,
    },

    /// A vector or point has the wrong length for the manifold it is used with.
    #[error("{what}: expected length {expected}, got {got}")]
    Length {
        /// What was being checked.
        what: &'static str,
        /// The expected length.
        expected: usize,
        /// The length given.
        got: usize,
    },

    /// Something was asked of an empty set.
    #[error("no {what}")]
    Empty {
        /// What is missing (`points to average`, `recordings`, ...).
        what: &'static str,
    },

    /// A weight is negative or not finite.
    #[error("weights must be finite and non-negative, got {value}")]
    BadWeight {
        /// The offending weight.
        value: f64,
    },

    /// Weights that sum to zero.
    #[error("weights sum to zero")]
    ZeroWeights,

    /// Fewer samples than mixture components.
    #[error("{samples} samples for {components} mixture components")]
    TooFewSamples {
        /// Samples given.
        samples: usize,
        /// Components asked for.
        components: usize,
    },

    /// Data with a NaN or an infinity.
    #[error("{what} contain non-finite values")]
    NonFinite {
        /// What was given (`data`, ...).
        what: &'static str,
    },

    /// A label outside `0..components`.
    #[error("label {label} for {components} mixture components")]
    BadLabel {
        /// The label.
        label: usize,
        /// Components.
        components: usize,
    },

    /// A mixture component with no sample.
    #[error("component {component} has no samples")]
    EmptyComponent {
        /// The component.
        component: usize,
    },

    /// A stage of the staging has no samples (too many stages for the data).
    #[error("stage {stage} has no samples; use fewer stages")]
    EmptyStage {
        /// The stage (0-based).
        stage: usize,
    },

    /// A take has no demonstrated poses.
    #[error("{take}: no /demo/ee_pose messages")]
    EmptyTake {
        /// The take's file name.
        take: String,
    },

    /// Takes of different dimensions (planar and spatial) in one analysis.
    #[error("{take}: {dimension}-D among {expected}-D takes")]
    MixedDimensions {
        /// The take's file name.
        take: String,
        /// Its dimension.
        dimension: usize,
        /// The first take's.
        expected: usize,
    },

    /// An analysis was given no takes.
    #[error("no takes to analyse")]
    NoTakes,

    /// A stored Skill (`analysis.json`) is malformed.
    #[error("{}malformed analysis: `{field}`: {reason}", in_file(path.as_deref()))]
    MalformedSkill {
        /// The file, where the Skill was read from one.
        path: Option<PathBuf>,
        /// The field, a path like `stages[2].candidates[0].mean`.
        field: String,
        /// What is wrong.
        reason: String,
    },

    /// A stored Skill (`analysis.json`) is not the JSON it should be.
    #[error("{}: not an analysis: {source}", path.display())]
    SkillJson {
        /// The file.
        path: PathBuf,
        /// serde_json's error (line and column).
        #[source]
        source: serde_json::Error,
    },

    /// A (regularised) covariance is not positive definite, so no density can be computed.
    #[error(
        "covariance is not positive definite (dimension {dimension}); increase the regulariser"
    )]
    NotPositiveDefinite {
        /// The covariance's dimension.
        dimension: usize,
    },

    /// A JSON message (or document) that does not parse or does not have the expected fields.
    #[error("invalid JSON: {source}")]
    Json {
        /// serde_json's error.
        source: serde_json::Error,
    },

    /// Takes of one analysis that name different objects or tasks.
    #[error(
        "{take}: object `{got}` differs from `{expected}` of {first}; one analysis is one object"
    )]
    ObjectMismatch {
        /// The take that differs.
        take: String,
        /// The first take.
        first: String,
        /// Its task and object.
        got: String,
        /// The first take's task and object.
        expected: String,
    },

    /// An articulated task whose recordings do not describe the hinge.
    #[error(
        "{take}: the box-opening task needs the object's `hinge` (axis, point, radius, opening_deg) in its metadata"
    )]
    MissingHinge {
        /// The recording.
        take: String,
    },

    /// An output file exists and `--force` was not given.
    #[error("{}: already exists (use --force to overwrite)", path.display())]
    Exists {
        /// The file.
        path: PathBuf,
    },

    /// A figure could not be drawn or written.
    #[error("{}: cannot draw figure: {source}", path.display())]
    Figure {
        /// The file.
        path: PathBuf,
        /// plotters' error.
        source: Box<dyn std::error::Error + Send + Sync>,
    },

    /// A JSON document of a bundle (`metrics.json`) that does not parse or lacks a field.
    #[error("{}: {source}", path.display())]
    BadDocument {
        /// The file.
        path: PathBuf,
        /// serde_json's error (its line and column).
        source: serde_json::Error,
    },

    /// A figure a page needs is not in the bundle.
    #[error("{}: missing; rebuild the bundle's figures with `geomimic report`", path.display())]
    MissingFigure {
        /// The figure's file.
        path: PathBuf,
    },

    /// A recording changed since the bundle that names it was made.
    #[error("{}: sha256 {got} differs from {expected} recorded in {}", path.display(), bundle.display())]
    RecordingChanged {
        /// The recording.
        path: PathBuf,
        /// The bundle's `metrics.json`.
        bundle: PathBuf,
        /// The hash the bundle recorded.
        expected: String,
        /// The file's hash now.
        got: String,
    },

    /// Two bundles of different analyses cannot be compared.
    #[error("{} and {}: bundles of different analyses ({reason})", baseline.display(), candidate.display())]
    DifferentAnalyses {
        /// The baseline bundle.
        baseline: PathBuf,
        /// The candidate bundle.
        candidate: PathBuf,
        /// What differs.
        reason: String,
    },

    /// A job failed on one analysis: which one, and why.
    #[error("analysis `{name}`{}: {source}", file.as_ref().map(|f| format!(" ({})", f.display())).unwrap_or_default())]
    InAnalysis {
        /// The analysis' name.
        name: String,
        /// Its file, where it came from one.
        file: Option<PathBuf>,
        /// What went wrong.
        source: Box<Error>,
    },

    /// Two analyses of one job have the same name, so their bundles would collide.
    #[error("two analyses are named `{name}`; their bundles would collide")]
    DuplicateAnalysis {
        /// The name.
        name: String,
    },

    /// A folder that should hold analysis files holds none.
    #[error("{}: no *.toml analyses", dir.display())]
    NoAnalyses {
        /// The folder.
        dir: PathBuf,
    },

    /// A folder given to `merge` is not a shard of a sweep, or its manifest is malformed.
    #[error("{}: not a shard of `geomimic replay --shard` ({reason})", path.display())]
    NotAShard {
        /// The shard's manifest.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },

    /// Shards given to `merge` do not make up one sweep.
    #[error("{}: {reason}", shard.display())]
    ShardMismatch {
        /// The shard folder that does not fit.
        shard: PathBuf,
        /// How it does not fit.
        reason: String,
    },

    /// A key or value of a sweep file's `[grid]` that cannot be run.
    #[error("{}: grid key `{key}`: {reason}", path.display())]
    BadGrid {
        /// The sweep file.
        path: PathBuf,
        /// The dotted key.
        key: String,
        /// What is wrong.
        reason: String,
    },

    /// `sweep --resume` on a folder that holds the work of another sweep file.
    #[error(
        "{}: holds the work of {} (sha256 {found}), not of this sweep file (sha256 {expected}); \
         give another --out, or --force to replace it",
        dir.display(),
        other.display()
    )]
    OtherSweep {
        /// The output folder.
        dir: PathBuf,
        /// The sweep file its work is of.
        other: PathBuf,
        /// That file's sha256.
        found: String,
        /// This file's sha256.
        expected: String,
    },

    /// A unit of a sweep's work on disk that is not what its place says.
    #[error("{}: {reason}", path.display())]
    BadUnit {
        /// The unit file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },

    /// A table of demonstrations that cannot be read.
    #[error(transparent)]
    Table(#[from] TableError),

    /// An MCAP recording that cannot be read or written.
    #[error(transparent)]
    Mcap(#[from] McapError),

    /// A robot model or joint values that cannot be used.
    #[error(transparent)]
    Robot(#[from] RobotError),

    /// A setting or a settings file that is invalid.
    #[error(transparent)]
    Settings(#[from] SettingsError),

    /// The Rerun SDK's failure.
    #[error(transparent)]
    Rerun(#[from] RerunError),
}

/// `"FILE: "` for an error that may name its file.
fn in_file(path: Option<&std::path::Path>) -> String {
    path.map(|p| format!("{}: ", p.display()))
        .unwrap_or_default()
}

// ------------------------------------------------------------------------------------------------
// Errors reading demonstration tables: CSV and Parquet files of poses, marker tracks.

/// A table of demonstrations (CSV or Parquet) that cannot be read: the file, the 1-based data row
/// (the header not counted), the column and the offending value.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TableError {
    /// A file's extension does not name a format geomimic reads.
    #[error("{}: unsupported format (expected .csv or .parquet)", path.display())]
    UnsupportedFormat {
        /// The file.
        path: PathBuf,
    },

    /// The table library (polars) could not read or write the file.
    #[error("{}: cannot read table: {source}", path.display())]
    Polars {
        /// The file.
        path: PathBuf,
        /// polars' error.
        source: polars::error::PolarsError,
    },

    /// A CSV row has more or fewer fields than the header.
    #[error("{}: row {row} has {fields} fields, the header has {expected}", path.display())]
    RaggedRow {
        /// The file.
        path: PathBuf,
        /// 1-based data row.
        row: usize,
        /// Fields in the row.
        fields: usize,
        /// Fields in the header.
        expected: usize,
    },

    /// A required column is missing.
    #[error("{}: missing column `{column}` ({expected}; found: {})", path.display(), found.join(", "))]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The missing column.
        column: String,
        /// The columns that were expected.
        expected: String,
        /// The columns present in the file.
        found: Vec<String>,
    },

    /// A cell is empty, is not a number, or is not finite.
    #[error("{}: row {row}, column `{column}`: {reason} (value: {value:?})", path.display())]
    BadValue {
        /// The file.
        path: PathBuf,
        /// 1-based data row (the header is not counted).
        row: usize,
        /// The column.
        column: String,
        /// The cell as text.
        value: String,
        /// Why it was rejected.
        reason: &'static str,
    },

    /// A quaternion is zero (or too close to zero to normalise).
    #[error("{}: row {row}: quaternion (qw, qx, qy, qz) has norm {norm:e}, cannot be normalised", path.display())]
    ZeroQuaternion {
        /// The file.
        path: PathBuf,
        /// 1-based data row.
        row: usize,
        /// Its norm.
        norm: f64,
    },

    /// A table has a header but no data rows.
    #[error("{}: no data rows", path.display())]
    NoRows {
        /// The file.
        path: PathBuf,
    },

    /// Times that do not strictly increase within a take.
    #[error("{}: row {row}, column `t`: time {got} ns {} the previous row's {previous} ns{}", path.display(), if *duplicate { "repeats" } else { "is before" }, if *duplicate { "" } else { " (use --sort to sort by time)" })]
    TimeOrder {
        /// The file.
        path: PathBuf,
        /// 1-based data row.
        row: usize,
        /// The previous time, ns.
        previous: u64,
        /// This row's time, ns.
        got: u64,
        /// Whether it equals the previous one.
        duplicate: bool,
    },

    /// An error at a data row of a file.
    #[error("{}: row {row}: {source}", path.display())]
    AtRow {
        /// The file.
        path: PathBuf,
        /// 1-based data row.
        row: usize,
        /// The error.
        source: Box<Error>,
    },

    /// A marker id given on the command line never appears in the track.
    #[error("{}: the {role} marker {id} is never seen (markers in the file: {present})", path.display())]
    UnknownMarker {
        /// The file.
        path: PathBuf,
        /// The id given.
        id: u32,
        /// `hand` or `object`.
        role: &'static str,
        /// The ids present.
        present: String,
    },
}

// ------------------------------------------------------------------------------------------------
// Errors reading and writing MCAP recordings and their messages (JSON, CDR).

/// An MCAP recording that cannot be read or written: the file, the topic and the message.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum McapError {
    /// A recordings pattern that matches no file.
    #[error("no recordings match {}", pattern.display())]
    NoRecordingsMatch {
        /// The pattern.
        pattern: PathBuf,
    },

    /// A recording is damaged (read up to the damage, but an analysis needs it whole).
    #[error("{}: damaged: {message}", path.display())]
    Damaged {
        /// The recording.
        path: PathBuf,
        /// What the reader found.
        message: String,
    },

    /// An error in one message of a recording.
    #[error("{}: topic `{topic}`, message {message} (log time {log_time} ns): {source}", path.display())]
    AtMessage {
        /// The recording.
        path: PathBuf,
        /// The message's topic.
        topic: String,
        /// 1-based index of the message on its topic.
        message: usize,
        /// Its log time, ns.
        log_time: u64,
        /// What is wrong with it.
        source: Box<Error>,
    },

    /// A CDR-encoded (ROS 2) message that cannot be decoded.
    #[error("invalid CDR: {reason}")]
    Cdr {
        /// What is wrong (the field that could not be read).
        reason: String,
    },

    /// A message encoding the reader does not decode.
    #[error("message encoding `{encoding}` is not {expected}")]
    UnsupportedEncoding {
        /// The channel's encoding.
        encoding: String,
        /// What is read (`cdr or json`, ...).
        expected: &'static str,
    },

    /// A JointState message with a joint name but no position for it.
    #[error("no position for joint `{joint}`")]
    MissingPosition {
        /// The joint.
        joint: String,
    },

    /// Log times that do not increase within a topic being read.
    #[error("log time does not increase (previous {previous} ns)")]
    LogTimeOrder {
        /// The previous message's log time, ns.
        previous: u64,
    },

    /// A topic with no messages in the recording (or not of the kind wanted).
    #[error("{}: no messages on topic `{topic}` ({kind} topics: {})", path.display(), if found.is_empty() { "none".to_string() } else { found.join(", ") })]
    NoSuchTopic {
        /// The recording.
        path: PathBuf,
        /// The topic asked for.
        topic: String,
        /// Which topics `found` lists (`sensor_msgs/msg/JointState`, `the file's`).
        kind: String,
        /// The topics of that kind present, sorted.
        found: Vec<String>,
    },

    /// A recording with no topic of a schema that is needed.
    #[error("{}: no {schema} messages", path.display())]
    NoTopicOfSchema {
        /// The recording.
        path: PathBuf,
        /// The schema.
        schema: &'static str,
    },

    /// Several topics of the schema, and none chosen.
    #[error("{}: several {schema} topics ({}); choose one with --topic", path.display(), topics.join(", "))]
    AmbiguousTopic {
        /// The recording.
        path: PathBuf,
        /// The schema.
        schema: &'static str,
        /// The topics of that schema.
        topics: Vec<String>,
    },

    /// A topic whose schema a command does not read.
    #[error("{}: topic `{topic}` has schema `{schema}`, which {command} does not read", path.display())]
    UnsupportedSchema {
        /// The recording.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Its schema.
        schema: String,
        /// The command (`export`, ...).
        command: &'static str,
    },

    /// A message that could not be encoded for writing.
    #[error("{}: cannot encode a message on `{topic}`: {source}", path.display())]
    Encode {
        /// The recording being written.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// serde_json's error.
        source: serde_json::Error,
    },

    /// A recording writer used after [`crate::store::RecordingWriter::finish`] (a broken
    /// invariant of the caller).
    #[error("{}: the recording writer is already finished", path.display())]
    WriterFinished {
        /// The recording.
        path: PathBuf,
    },

    /// A file is not MCAP.
    #[error("{}: not an MCAP file ({reason})", path.display())]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },

    /// Log times went backwards on a channel.
    #[error("topic `{topic}`: log time {got} ns is before the previous {previous} ns")]
    TimeNotMonotonic {
        /// The topic.
        topic: String,
        /// The previous log time.
        previous: u64,
        /// The new one.
        got: u64,
    },

    /// A joint of the robot is missing from a JointState message.
    #[error("{}: message {message}: no joint `{joint}` (message has: {present})", path.display())]
    JointMissing {
        /// The file.
        path: PathBuf,
        /// 1-based message index on the topic.
        message: usize,
        /// The robot's joint.
        joint: String,
        /// The names in the message.
        present: String,
    },
}

// ------------------------------------------------------------------------------------------------
// Errors of the robot model: URDF parsing (urdf-rs's error kept as the source) and kinematics.

/// A robot model that cannot be built from its URDF, or joint values it does not admit.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RobotError {
    /// A URDF could not be parsed.
    #[error("{file}: invalid URDF: {source}")]
    Urdf {
        /// The file (or "built-in ...").
        file: String,
        /// urdf-rs's error.
        source: urdf_rs::UrdfError,
    },

    /// A URDF parses but describes a robot geomimic cannot use (a zero axis, a joint naming an
    /// unknown link, no root, several roots).
    #[error("{file}: unsupported robot: {reason}")]
    UnsupportedRobot {
        /// The file (or "built-in ...").
        file: String,
        /// What is wrong, naming the joint or link.
        reason: String,
    },

    /// A frame (link) that the robot does not have.
    #[error("unknown frame `{frame}` (frames: {known})")]
    UnknownFrame {
        /// The name given.
        frame: String,
        /// The robot's links.
        known: String,
    },

    /// A joint vector of the wrong length.
    #[error("expected {expected} joint values ({joints}), got {got}")]
    JointCount {
        /// Number of movable joints.
        expected: usize,
        /// Number given.
        got: usize,
        /// Their names, in order.
        joints: String,
    },

    /// A joint value outside the joint's limits (or not finite).
    #[error("joint `{joint}`: q = {q} is outside its limits [{lo}, {hi}]")]
    JointOutOfLimit {
        /// The joint.
        joint: String,
        /// The value given.
        q: f64,
        /// Lower limit.
        lo: f64,
        /// Upper limit.
        hi: f64,
    },
}

// ------------------------------------------------------------------------------------------------
// Errors of settings: a value out of its range, or a TOML file that does not parse as the settings.

/// A setting out of its valid range, or a settings file (TOML) that is not the settings it should hold.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SettingsError {
    /// A setting is out of its valid range.
    #[error("invalid setting `{field}`: {reason}")]
    Invalid {
        /// The setting.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },

    /// A settings file (TOML) cannot be read as the settings it should hold.
    #[error("{}: {what}: {source}", path.display())]
    Toml {
        /// The file.
        path: PathBuf,
        /// What it holds (`analysis settings`, `trial settings`, ...).
        what: &'static str,
        /// The TOML parser's error (line, column and the field), boxed: it is large.
        #[source]
        source: Box<toml::de::Error>,
    },
}

// ------------------------------------------------------------------------------------------------
// Errors of the Rerun SDK while a recording is built or encoded.

/// The Rerun SDK refused data or could not encode the recording.
#[derive(Debug, thiserror::Error)]
#[error("{}: Rerun: {source}", path.display())]
pub struct RerunError {
    /// The `.rrd` file.
    pub path: PathBuf,
    /// The SDK's error.
    #[source]
    pub source: Box<dyn std::error::Error + Send + Sync>,
}
