// apps/csv_table: the numeric CSV reader of mfcc/di input and the field-list
// writer of analyze's tables.
#include "apps/common/csv_table.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <sstream>
#include <string>

using driveby::app::CsvCell;
using driveby::app::CsvTable;

TEST(AppCsvTable, SkipsAUtf8ByteOrderMark) {
  // Spreadsheets export UTF-8 with a BOM; TOML accepts one, so must the CSV.
  std::istringstream in("\xEF\xBB\xBFt,a\n0,1.5\n1,2.5\n");
  const CsvTable t = CsvTable::parse(in, "bom.csv");
  ASSERT_TRUE(t.has("t"));
  EXPECT_EQ(t.names().front(), "t");
  EXPECT_EQ(t.column("t")[1], 1.0);
  EXPECT_EQ(t.column("a")[0], 1.5);
}

TEST(AppCsvTable, CellsFormatLikeTheStudyFiles) {
  EXPECT_EQ(CsvCell(0.1).text, "0.1");
  EXPECT_EQ(CsvCell(std::nan("")).text, "");
  EXPECT_EQ(CsvCell(std::size_t{12}).text, "12");
  EXPECT_EQ(CsvCell(true).text, "1");
  EXPECT_EQ(CsvCell("a, b").text, "\"a, b\"");
  EXPECT_EQ(CsvCell("say \"x\"").text, "\"say \"\"x\"\"\"");
}
