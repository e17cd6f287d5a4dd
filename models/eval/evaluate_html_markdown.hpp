#pragma once
// report.md's markdown as HTML for report.html (internal to evaluate_html*.cpp). It covers what
// render_report writes: headings, pipe tables, "- " lists, paragraphs, **bold**, `code` and image
// lines (which become links to the PNG beside the page); any other text is shown escaped.
#include <string>

namespace mg::eval {

std::string markdown_to_html(const std::string& md);

// &, <, >, " as HTML entities.
std::string html_escape(const std::string& s);

}  // namespace mg::eval
