#pragma once
// What a reload did (a render scene, the dataset, shaders): done, or refused
// with why, the previous version serving on.

#include <marion/core/Assert.h>

#include <string>
#include <utility>

namespace marion::server {

class [[nodiscard]] ReloadResult {
public:
    static ReloadResult done() { return {}; }
    static ReloadResult refused(std::string why) {
        MARION_ASSERT(!why.empty(), "a refused reload says why");
        ReloadResult result;
        result.mWhy = std::move(why);
        return result;
    }

    [[nodiscard]] bool ok() const noexcept { return mWhy.empty(); }
    // Why it was refused; empty when ok().
    [[nodiscard]] const std::string& why() const noexcept { return mWhy; }

private:
    ReloadResult() = default;
    std::string mWhy;
};

} // namespace marion::server
