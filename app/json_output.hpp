#pragma once
// `--out DIR` of the commands that print figures (validate, bench): the same figures as
// their --json form, written to DIR/NAME (DIR made where missing; through a temporary
// name and a rename, so no half-written file is left), whatever the printed form.
#include <string>

#include <nlohmann/json.hpp>

namespace app {

// Called after the figures are printed (a file that cannot be written then loses none):
// flushes stdout, writes, and says "wrote PATH" on stderr.
void write_json_output(const std::string& dir, const std::string& name, const nlohmann::json& j);

}  // namespace app
