// report.md's markdown subset as HTML (evaluate_html_markdown.hpp).
#include "models/eval/evaluate_html_markdown.hpp"

#include <algorithm>
#include <sstream>
#include <vector>

namespace mg::eval {

namespace {

bool starts(const std::string& s, const char* p) { return s.rfind(p, 0) == 0; }

// Escaped text with `code` spans and **bold**; code spans are not scanned for bold.
std::string inline_html(const std::string& s) {
  std::string out;
  bool code = false, bold = false;
  for (size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '`') {
      out += code ? "</code>" : "<code>";
      code = !code;
    } else if (!code && s.compare(i, 2, "**") == 0) {
      out += bold ? "</strong>" : "<strong>";
      bold = !bold;
      ++i;
    } else {
      out += html_escape(std::string(1, s[i]));
    }
  }
  if (code) out += "</code>";
  if (bold) out += "</strong>";
  return out;
}

std::vector<std::string> cells(const std::string& row) {
  std::vector<std::string> out;
  std::string cur;
  for (size_t i = 1; i < row.size(); ++i) {  // row[0] is the leading '|'
    if (row[i] != '|') {
      cur += row[i];
      continue;
    }
    const size_t b = cur.find_first_not_of(' '), e = cur.find_last_not_of(' ');
    out.push_back(b == std::string::npos ? "" : cur.substr(b, e - b + 1));
    cur.clear();
  }
  return out;
}

bool separator_row(const std::vector<std::string>& c) {
  for (auto& x : c)
    if (x.empty() || x.find_first_not_of("-:") != std::string::npos) return false;
  return !c.empty();
}

void table(std::ostream& o, const std::vector<std::string>& rows) {
  o << "<table>\n";
  for (size_t r = 0; r < rows.size(); ++r) {
    const auto c = cells(rows[r]);
    if (r == 1 && separator_row(c)) continue;
    const char* tag = r == 0 ? "th" : "td";
    o << "<tr>";
    for (auto& x : c) o << "<" << tag << ">" << inline_html(x) << "</" << tag << ">";
    o << "</tr>\n";
  }
  o << "</table>\n";
}

}  // namespace

std::string html_escape(const std::string& s) {
  std::string out;
  for (char ch : s) {
    switch (ch) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += ch;
    }
  }
  return out;
}

std::string markdown_to_html(const std::string& md) {
  std::istringstream in(md);
  std::ostringstream o;
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  std::string para;
  auto flush = [&] {
    if (!para.empty()) o << "<p>" << inline_html(para) << "</p>\n";
    para.clear();
  };
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::string& l = lines[i];
    if (l.empty()) {
      flush();
    } else if (starts(l, "#")) {
      flush();
      const size_t level = l.find_first_not_of('#');
      const int h = int(std::min<size_t>(level, 6)) + 1;  // the page's own <h1> is above the report
      o << "<h" << std::min(h, 6) << ">" << inline_html(l.substr(std::min(l.size(), level + 1))) << "</h"
        << std::min(h, 6) << ">\n";
    } else if (starts(l, "|")) {
      flush();
      std::vector<std::string> rows;
      for (; i < lines.size() && starts(lines[i], "|"); ++i) rows.push_back(lines[i]);
      --i;
      table(o, rows);
    } else if (starts(l, "- ")) {
      flush();
      o << "<ul>\n";
      for (; i < lines.size() && starts(lines[i], "- "); ++i)
        o << "<li>" << inline_html(lines[i].substr(2)) << "</li>\n";
      --i;
      o << "</ul>\n";
    } else if (starts(l, "![") && l.find("](") != std::string::npos && l.back() == ')') {
      flush();
      const size_t mid = l.find("](");
      const std::string alt = l.substr(2, mid - 2), src = l.substr(mid + 2, l.size() - mid - 3);
      o << "<p class=\"figure-link\">Static figure " << html_escape(alt) << ": <a href=\"" << html_escape(src) << "\">"
        << html_escape(src) << "</a> (the PNG beside this page)</p>\n";
    } else {
      para += (para.empty() ? "" : " ") + l;
    }
  }
  flush();
  return o.str();
}

}  // namespace mg::eval
