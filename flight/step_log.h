// The columns of a control step's record (StepRecord) as CSV: one table gives each column's name
// and value, so a header and its rows cannot drift apart. The simulator's trace.csv and
// quadland-onboard's --log both write these columns (the trace adds truth and autopilot columns),
// so a replay compares column by column.
#pragma once

#include <ostream>
#include <vector>

#include "flight/flight_stack.h"

namespace quadland::flight {

template <typename Row>
struct CsvColumn {
  const char* name;
  void (*write)(std::ostream&, const Row&);
};

const std::vector<CsvColumn<StepRecord>>& StepColumns();

// Header and row writers over any column table.
template <typename Row>
void WriteCsvHeader(std::ostream& o, const std::vector<CsvColumn<Row>>& columns, bool first) {
  for (const auto& c : columns) {
    if (!first) o << ',';
    o << c.name;
    first = false;
  }
}

template <typename Row>
void WriteCsvRow(std::ostream& o, const std::vector<CsvColumn<Row>>& columns, const Row& row,
                 bool first) {
  for (const auto& c : columns) {
    if (!first) o << ',';
    c.write(o, row);
    first = false;
  }
}

}  // namespace quadland::flight
