//! Presentation: tables, figures and the report, written from results already computed.

pub mod figures;
pub mod report;
pub mod tables;
