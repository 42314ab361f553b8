#pragma once
// The operator's page (src/web/page.html), compiled in as a string at configure time.

namespace snomote::web {
extern const char kPageHtml[];
}
