#include "common/util/csv.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace concepttree::util {
namespace {

using ::testing::HasSubstr;

TEST(Csv, Rfc4180Quoting) {
  auto t = ParseCsv("a,label\r\n1.5,\"move(mango, fridge)\"\r\n2,\"say \"\"hi\"\"\"\n3,\"two\nlines\"\n", "x.csv");
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_EQ(t->header, (std::vector<std::string>{"a", "label"}));
  ASSERT_EQ(t->rows.size(), 3u);
  EXPECT_EQ(t->rows[0][1], "move(mango, fridge)");
  EXPECT_EQ(t->rows[1][1], "say \"hi\"");
  EXPECT_EQ(t->rows[2][1], "two\nlines");
  EXPECT_EQ(t->row_lines, (std::vector<int>{2, 3, 4}));
  EXPECT_EQ(t->ColumnIndex("label"), 1);
  EXPECT_EQ(t->ColumnIndex("nope"), -1);
}

TEST(Csv, EmptyFieldsAndBlankLines) {
  auto t = ParseCsv("a,b\n,\n\n1,2", "x.csv");
  ASSERT_TRUE(t.ok()) << t.status();
  ASSERT_EQ(t->rows.size(), 2u);
  EXPECT_EQ(t->rows[0][0], "");
  EXPECT_EQ(t->rows[1][1], "2");
}

TEST(Csv, ErrorsNameFileAndLine) {
  EXPECT_THAT(ParseCsv("a,b\n1,2\n3\n", "f.csv").status().message(), HasSubstr("f.csv:3: row has 1 fields"));
  EXPECT_THAT(ParseCsv("a,b\n1,\"2\n", "f.csv").status().message(), HasSubstr("f.csv:2: unterminated"));
  EXPECT_THAT(ParseCsv("a,b\n1,\"2\"x\n", "f.csv").status().message(), HasSubstr("text after a closing quote"));
  EXPECT_THAT(ParseCsv("a,b\n1,2\"\n", "f.csv").status().message(), HasSubstr("quote inside an unquoted field"));
  EXPECT_THAT(ParseCsv("", "f.csv").status().message(), HasSubstr("empty CSV"));
  EXPECT_THAT(ParseCsv("a,a\n", "f.csv").status().message(), HasSubstr("duplicate column name 'a'"));
}

TEST(Csv, NumbersAreStrict) {
  auto t = ParseCsv("x\n1e-3\n nan\nabc\n1e999\n\"\"\n 2.5 \n", "n.csv");
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(*ParseCsvNumber(*t, 0, 0), 1e-3);
  EXPECT_THAT(ParseCsvNumber(*t, 1, 0).status().message(), HasSubstr("n.csv:3: column 'x': value is NaN"));
  EXPECT_THAT(ParseCsvNumber(*t, 2, 0).status().message(), HasSubstr("'abc' is not a number"));
  EXPECT_THAT(ParseCsvNumber(*t, 3, 0).status().message(), HasSubstr("infinite or out of range"));
  EXPECT_THAT(ParseCsvNumber(*t, 4, 0).status().message(), HasSubstr("empty value"));
  EXPECT_EQ(*ParseCsvNumber(*t, 5, 0), 2.5);
}

TEST(Csv, EscapeRoundTrips) {
  const std::string f = "move(mango, \"fridge\")";
  auto t = ParseCsv("h\n" + CsvEscape(f) + "\n");
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->rows[0][0], f);
  EXPECT_EQ(CsvEscape("plain"), "plain");
}

TEST(Files, WriteIsAtomicAndReadReportsMissing) {
  const std::string p = ::testing::TempDir() + "/ct_file_test.txt";
  ASSERT_TRUE(WriteFile(p, "hello").ok());
  EXPECT_EQ(*ReadFile(p), "hello");
  EXPECT_EQ(ReadFile(p + ".missing").status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace concepttree::util
