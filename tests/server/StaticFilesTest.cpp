// The web client's files (server/src/StaticFiles.h): what lies under the
// root is served with its MIME type; nothing else, however it is spelt.
#include "StaticFiles.h"
#include "TestSupport.h"

#include <gtest/gtest.h>

#include <filesystem>

namespace marion::server {
namespace {

namespace fs = std::filesystem;

class StaticFilesTest : public ::testing::Test {
protected:
    StaticFilesTest() {
        mRoot = mScratch.path() / "web";
        mScratch.write("web/index.html", "<html></html>");
        mScratch.write("web/app.js", "1");
        mScratch.write("web/css/style.css", "a{}");
        mScratch.write("web/img/a b.png", "png");
        mScratch.write("web/.secret", "no");
        mScratch.write("web/empty/keep.txt", "x");
        mScratch.write("outside.txt", "private");
        fs::create_symlink(mScratch.path() / "outside.txt", mRoot / "link.txt");
    }
    test::ScratchDir mScratch;
    fs::path mRoot;
};

TEST_F(StaticFilesTest, FilesUnderTheRootAreServedWithTheirMimeType) {
    const StaticFiles files(mRoot);
    StaticFile file = files.resolve("/");
    ASSERT_EQ(file.status, 200) << file.reason;
    EXPECT_EQ(file.path.filename(), "index.html");
    EXPECT_EQ(file.mimeType, "text/html; charset=utf-8");
    file = files.resolve("/app.js?v=3");
    ASSERT_EQ(file.status, 200);
    EXPECT_EQ(file.mimeType, "text/javascript; charset=utf-8");
    file = files.resolve("/css/style.css#top");
    ASSERT_EQ(file.status, 200);
    EXPECT_EQ(file.mimeType, "text/css; charset=utf-8");
    file = files.resolve("/img/a%20b.png");
    ASSERT_EQ(file.status, 200) << file.reason;
    EXPECT_EQ(file.mimeType, "image/png");
    EXPECT_EQ(files.resolve("/css/../app.js").status, 403); // ".." is never walked
}

TEST_F(StaticFilesTest, EscapesAreRefusedHoweverTheyAreSpelt) {
    const StaticFiles files(mRoot);
    for (const char* target :
         {"/../outside.txt", "/%2e%2e/outside.txt", "/%2E%2E/outside.txt", "/css/../../outside.txt",
          "/..%2foutside.txt", "/..%5coutside.txt", "/a%00b", "/%zz", "/%2", "relative.txt", "",
          "/link.txt", "/.secret", "/.%2e/outside.txt"}) {
        const StaticFile file = files.resolve(target);
        EXPECT_NE(file.status, 200) << target;
        EXPECT_TRUE(file.path.empty()) << target;
        EXPECT_FALSE(file.reason.empty()) << target;
    }
}

TEST_F(StaticFilesTest, AFolderServesItsIndexOrNothing) {
    const StaticFiles files(mRoot);
    EXPECT_EQ(files.resolve("/empty/").status, 404);
    EXPECT_EQ(files.resolve("/empty").status, 404);
    EXPECT_EQ(files.resolve("/nothing-here.js").status, 404);
}

TEST_F(StaticFilesTest, AMissingRootServesNothing) {
    const StaticFiles files(mScratch.path() / "no-such-folder");
    EXPECT_EQ(files.resolve("/").status, 404);
    EXPECT_EQ(files.resolve("/index.html").status, 404);
}

TEST(MimeTypeTest, KnownExtensionsInAnyCase) {
    EXPECT_EQ(mimeTypeFor("a/B.JS"), "text/javascript; charset=utf-8");
    EXPECT_EQ(mimeTypeFor("x.svg"), "image/svg+xml");
    EXPECT_EQ(mimeTypeFor("x.webmanifest"), "application/manifest+json");
    EXPECT_EQ(mimeTypeFor("x.unknown"), "application/octet-stream");
    EXPECT_EQ(mimeTypeFor("README"), "application/octet-stream");
}

} // namespace
} // namespace marion::server
