// Reading the reports' CSV tables (evaluations.csv, confirm.csv, curves.csv) in tests: the
// report quotes every text field, doubles a quote inside one and never writes a newline
// inside one, so a line is a row.
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

namespace tumbler_test {

// One CSV line as its fields, quotes removed.
inline std::vector<std::string> csv_fields(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        cur += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        cur += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}

// A CSV table as rows of column name -> cell. A row whose field count is not the header's
// fails the test; a missing column throws at .at(), which fails it too.
inline std::vector<std::map<std::string, std::string>> read_csv_rows(const std::filesystem::path& path) {
  std::ifstream f(path);
  std::string line;
  std::vector<std::map<std::string, std::string>> rows;
  if (!std::getline(f, line)) return rows;
  const std::vector<std::string> header = csv_fields(line);
  while (std::getline(f, line)) {
    const std::vector<std::string> cells = csv_fields(line);
    EXPECT_EQ(cells.size(), header.size()) << path << ": " << line;
    std::map<std::string, std::string> row;
    for (std::size_t i = 0; i < header.size() && i < cells.size(); ++i) row[header[i]] = cells[i];
    rows.push_back(std::move(row));
  }
  return rows;
}

}  // namespace tumbler_test
