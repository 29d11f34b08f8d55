//! The results table, written row by row to `results.parquet` (Arrow, ZSTD, row groups of
//! [`ROW_GROUP_ROWS`]) and `results.csv` at once.

use std::fs::File;
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::builder::{BooleanBuilder, Float64Builder, Int64Builder, StringBuilder, UInt64Builder};
use arrow_array::{ArrayRef, RecordBatch};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::properties::WriterProperties;

use super::csv;
use super::error::CollectError;

/// Rows per Parquet row group; the Arrow builders hold at most this many rows.
pub const ROW_GROUP_ROWS: usize = 8192;

/// A results column's type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColumnType {
    /// Signed 64-bit integer.
    Int64,
    /// Unsigned 64-bit integer.
    UInt64,
    /// 64-bit float.
    Float64,
    /// Boolean.
    Boolean,
    /// UTF-8 text.
    Utf8,
}

impl ColumnType {
    /// The Arrow type.
    pub fn arrow(self) -> DataType {
        match self {
            Self::Int64 => DataType::Int64,
            Self::UInt64 => DataType::UInt64,
            Self::Float64 => DataType::Float64,
            Self::Boolean => DataType::Boolean,
            Self::Utf8 => DataType::Utf8,
        }
    }
}

/// A results column.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Its name (a summary key, an axis key, or a fixed name such as `run`).
    pub name: String,
    /// Its type.
    pub ty: ColumnType,
    /// Whether it may hold nulls.
    pub nullable: bool,
}

/// One value of a row. The writer converts an [`Cell::Int`] for a Float64 column; any other
/// mismatch of cell and column type is written as null.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cell<'a> {
    /// No value.
    Null,
    /// A signed integer.
    Int(i64),
    /// An unsigned integer.
    UInt(u64),
    /// A float.
    Float(f64),
    /// A boolean.
    Bool(bool),
    /// Text.
    Str(&'a str),
}

impl Cell<'_> {
    /// Appends the cell as a CSV field.
    pub fn push_csv(self, line: &mut String) {
        match self {
            Self::Null => {}
            Self::Int(i) => csv::push_i64(line, i),
            Self::UInt(u) => csv::push_u64(line, u),
            Self::Float(x) => csv::push_f64(line, x),
            Self::Bool(b) => line.push_str(if b { "true" } else { "false" }),
            Self::Str(s) => csv::push_str(line, s),
        }
    }

    /// The cell as it is stored in a column of type `ty`.
    fn for_column(self, ty: ColumnType) -> Self {
        match (self, ty) {
            (Self::Int(i), ColumnType::Float64) => Self::Float(i as f64),
            (Self::Int(_), ColumnType::Int64)
            | (Self::UInt(_), ColumnType::UInt64)
            | (Self::Float(_), ColumnType::Float64)
            | (Self::Bool(_), ColumnType::Boolean)
            | (Self::Str(_), ColumnType::Utf8) => self,
            _ => Self::Null,
        }
    }
}

/// An Arrow builder of one column.
enum Builder {
    Int64(Int64Builder),
    UInt64(UInt64Builder),
    Float64(Float64Builder),
    Boolean(BooleanBuilder),
    Utf8(StringBuilder),
}

impl Builder {
    fn new(ty: ColumnType) -> Self {
        match ty {
            ColumnType::Int64 => Self::Int64(Int64Builder::with_capacity(ROW_GROUP_ROWS)),
            ColumnType::UInt64 => Self::UInt64(UInt64Builder::with_capacity(ROW_GROUP_ROWS)),
            ColumnType::Float64 => Self::Float64(Float64Builder::with_capacity(ROW_GROUP_ROWS)),
            ColumnType::Boolean => Self::Boolean(BooleanBuilder::with_capacity(ROW_GROUP_ROWS)),
            ColumnType::Utf8 => Self::Utf8(StringBuilder::new()),
        }
    }

    /// Appends a cell already converted for this column.
    fn append(&mut self, cell: Cell<'_>) {
        match (self, cell) {
            (Self::Int64(b), Cell::Int(i)) => b.append_value(i),
            (Self::UInt64(b), Cell::UInt(u)) => b.append_value(u),
            (Self::Float64(b), Cell::Float(x)) => b.append_value(x),
            (Self::Boolean(b), Cell::Bool(v)) => b.append_value(v),
            (Self::Utf8(b), Cell::Str(s)) => b.append_value(s),
            (Self::Int64(b), _) => b.append_null(),
            (Self::UInt64(b), _) => b.append_null(),
            (Self::Float64(b), _) => b.append_null(),
            (Self::Boolean(b), _) => b.append_null(),
            (Self::Utf8(b), _) => b.append_null(),
        }
    }

    fn finish(&mut self) -> ArrayRef {
        match self {
            Self::Int64(b) => Arc::new(b.finish()),
            Self::UInt64(b) => Arc::new(b.finish()),
            Self::Float64(b) => Arc::new(b.finish()),
            Self::Boolean(b) => Arc::new(b.finish()),
            Self::Utf8(b) => Arc::new(b.finish()),
        }
    }
}

/// Writes the rows to the Parquet and CSV files as they come.
pub struct ResultsWriter {
    columns: Vec<Column>,
    schema: SchemaRef,
    builders: Vec<Builder>,
    rows_buffered: usize,
    parquet_path: PathBuf,
    parquet: ArrowWriter<File>,
    csv_path: PathBuf,
    csv: BufWriter<File>,
    line: String,
}

impl ResultsWriter {
    /// Creates both files and writes the CSV header.
    pub fn create(parquet_path: &Path, csv_path: &Path, columns: Vec<Column>) -> Result<Self, CollectError> {
        let schema: SchemaRef = Arc::new(Schema::new(
            columns
                .iter()
                .map(|c| Field::new(&c.name, c.ty.arrow(), c.nullable))
                .collect::<Vec<_>>(),
        ));
        let props = WriterProperties::builder()
            .set_compression(Compression::ZSTD(ZstdLevel::default()))
            .set_max_row_group_row_count(Some(ROW_GROUP_ROWS))
            .build();
        let file = File::create(parquet_path).map_err(CollectError::io(parquet_path))?;
        let parquet = ArrowWriter::try_new(file, schema.clone(), Some(props)).map_err(|source| {
            CollectError::Parquet {
                path: parquet_path.to_path_buf(),
                source,
            }
        })?;
        let mut csv = BufWriter::new(File::create(csv_path).map_err(CollectError::io(csv_path))?);
        let mut line = String::new();
        csv::push_header(&mut line, columns.iter().map(|c| c.name.as_str()));
        csv.write_all(line.as_bytes())
            .map_err(CollectError::io(csv_path))?;
        Ok(Self {
            builders: columns.iter().map(|c| Builder::new(c.ty)).collect(),
            columns,
            schema,
            rows_buffered: 0,
            parquet_path: parquet_path.to_path_buf(),
            parquet,
            csv_path: csv_path.to_path_buf(),
            csv,
            line,
        })
    }

    /// Appends one row: a cell per column, in column order (missing trailing cells are null).
    pub fn push_row(&mut self, cells: &[Cell<'_>]) -> Result<(), CollectError> {
        self.line.clear();
        for (i, (column, builder)) in self.columns.iter().zip(&mut self.builders).enumerate() {
            let cell = cells.get(i).copied().unwrap_or(Cell::Null).for_column(column.ty);
            builder.append(cell);
            if i > 0 {
                self.line.push(',');
            }
            cell.push_csv(&mut self.line);
        }
        self.line.push('\n');
        self.csv
            .write_all(self.line.as_bytes())
            .map_err(CollectError::io(&self.csv_path))?;
        self.rows_buffered += 1;
        if self.rows_buffered == ROW_GROUP_ROWS {
            self.flush_batch()?;
        }
        Ok(())
    }

    /// Writes the buffered rows as one record batch.
    fn flush_batch(&mut self) -> Result<(), CollectError> {
        if self.rows_buffered == 0 {
            return Ok(());
        }
        let arrays: Vec<ArrayRef> = self.builders.iter_mut().map(Builder::finish).collect();
        let batch = RecordBatch::try_new(self.schema.clone(), arrays)
            .map_err(|source| CollectError::Arrow { source })?;
        self.parquet
            .write(&batch)
            .map_err(|source| CollectError::Parquet {
                path: self.parquet_path.clone(),
                source,
            })?;
        self.rows_buffered = 0;
        Ok(())
    }

    /// Writes the last rows and closes both files.
    pub fn finish(mut self) -> Result<(), CollectError> {
        self.flush_batch()?;
        self.parquet.close().map_err(|source| CollectError::Parquet {
            path: self.parquet_path.clone(),
            source,
        })?;
        self.csv.flush().map_err(CollectError::io(&self.csv_path))?;
        Ok(())
    }
}
