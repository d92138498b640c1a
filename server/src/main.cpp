// marion-server: the remote-rendering server. This build lists the
// rendering devices the workers can run on (--list-devices); serving frames
// over WebSocket is the next stage of the server.

#include <marion/core/Device.h>
#include <marion/core/Error.h>
#include <marion/core/Logging.h>

#include <boost/program_options.hpp>

#include <iostream>
#include <string>

namespace po = boost::program_options;

int main(int argc, char** argv) {
    std::string logLevel;
    po::options_description description("marion-server: remote rendering of illustrated cells\n\n"
                                        "Options");
    // clang-format off
    description.add_options()
        ("help,h", "show this help and exit")
        ("list-devices", "print the rendering devices, one per line, and exit")
        ("log-level", po::value(&logLevel), "trace, debug, info, warn, error or off");
    // clang-format on
    po::variables_map values;
    try {
        po::store(po::parse_command_line(argc, argv, description), values);
        po::notify(values);
    } catch (const po::error& error) {
        std::cerr << "marion-server: " << error.what() << "\n(see marion-server --help)\n";
        return 2;
    }
    if (values.count("help") != 0) {
        std::cout << description << "\n";
        return 0;
    }
    try {
        marion::configureLogging(logLevel);
        if (values.count("list-devices") != 0) {
            for (const marion::DeviceInfo& device : marion::enumerateDevices()) {
                std::cout << device.describe() << "\n";
            }
            return 0;
        }
    } catch (const marion::Error& error) {
        std::cerr << "marion-server: " << error.what() << "\n";
        return 1;
    }
    std::cerr << "marion-server: this build can only --list-devices; the WebSocket server is "
                 "not part of it yet (render a frame with marion-render)\n";
    return 2;
}
